# The paper's "+ long-term memory": data augmentation, episodic memory and a long-term memory
# (100 slots) kept over a house's consecutive episodes; needs --model.model.reachability_checkpoint.
# Compose on a base (configs/ppo/cpu.yaml or paper.yaml).
model:
  init_args:
    model:
      augment: true
      memory: long_term
