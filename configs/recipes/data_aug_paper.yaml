# The "+ data augmentation" row of docs/results.md at paper scale: the RL baseline's recipe
# (rl_baseline_paper.yaml) with configs/ppo/variants/data_aug.yaml.
defaults: [rl_baseline_paper]
description: + data augmentation, near-goal input (paper scale; imitation, goal bearing, near-goal detector, hard fine-tuning)
vars: {variant: data_aug, augment: true}
