# The "+ episodic memory" row of docs/results.md at paper scale: the RL baseline's recipe
# (rl_baseline_paper.yaml) with configs/ppo/variants/ep_memory.yaml, without augmentation (the
# clone caches un-augmented frozen features; ep_memory_aug_cpu.yaml is the paper's variant).
defaults: [rl_baseline_paper]
description: + episodic memory without augmentation, near-goal input (paper scale; imitation, goal bearing, near-goal detector, hard fine-tuning)
vars: {variant: ep_memory, augment: false}
