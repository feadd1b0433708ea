# The paper's "+ episodic memory (with augmentation: the paper's variant)" row by the paper's own method at paper scale (paper_rl_baseline.yaml with
# configs/ppo/variants/ep_memory.yaml).
defaults: [paper_rl_baseline]
description: "+ episodic memory (with augmentation: the paper's variant) by the paper's method (paper scale; DD-PPO from scratch)"
vars: {variant: ep_memory}
