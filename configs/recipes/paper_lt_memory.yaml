# The paper's "+ long-term memory" row by the paper's own method at paper scale (paper_rl_baseline.yaml with
# configs/ppo/variants/lt_memory.yaml).
defaults: [paper_rl_baseline]
description: "+ long-term memory by the paper's method (paper scale; DD-PPO from scratch)"
vars: {variant: lt_memory}
