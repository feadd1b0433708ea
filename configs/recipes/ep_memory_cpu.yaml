# The "+ episodic memory" row of docs/results.md at CPU scale: the RL baseline's recipe
# (rl_baseline_cpu.yaml) with configs/ppo/variants/ep_memory.yaml, without augmentation (the
# clone caches un-augmented frozen features; ep_memory_aug_cpu.yaml is the paper's variant).
defaults: [rl_baseline_cpu]
description: + episodic memory without augmentation, near-goal input (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
vars: {variant: ep_memory, augment: false}
