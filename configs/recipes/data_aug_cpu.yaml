# The "+ data augmentation" row of docs/results.md at CPU scale: the RL baseline's recipe
# (rl_baseline_cpu.yaml) with configs/ppo/variants/data_aug.yaml.
defaults: [rl_baseline_cpu]
description: + data augmentation, near-goal input (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
vars: {variant: data_aug, augment: true}
