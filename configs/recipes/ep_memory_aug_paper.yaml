# The paper's variant, "+ episodic memory" on top of data augmentation, at paper scale through
# the RL baseline's recipe (rl_baseline_paper.yaml): configs/ppo/variants/ep_memory.yaml with
# augmentation kept in the clone and the fine-tuning.
defaults: [rl_baseline_paper]
description: + episodic memory with augmentation (the paper's variant), near-goal input (paper scale; imitation, goal bearing, near-goal detector, hard fine-tuning)
vars: {variant: ep_memory, augment: true}
seeds: [0]
