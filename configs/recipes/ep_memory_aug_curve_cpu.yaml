# The paper's variant, episodic memory on top of augmentation, given a fair chance (issue
# 46, item 3): data_aug_curve_cpu.yaml's recipe (the rows' stages, augmentation in the clone
# through cached augmented draws, 2x PPO on the act-time draw, learning curves) with
# configs/ppo/variants/ep_memory.yaml. Pair it with data_aug_curve_cpu on the same seeds.
defaults: [data_aug_curve_cpu]
description: + episodic memory with augmentation (the paper's variant), near-goal input, 2x PPO on the act-time augmentation draw, learning curves (CPU)
vars: {variant: ep_memory}
