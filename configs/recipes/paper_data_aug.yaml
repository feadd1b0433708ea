# The paper's "+ data augmentation" row by the paper's own method at paper scale (paper_rl_baseline.yaml with
# configs/ppo/variants/data_aug.yaml).
defaults: [paper_rl_baseline]
description: "+ data augmentation by the paper's method (paper scale; DD-PPO from scratch)"
vars: {variant: data_aug}
