# The paper's "+ episodic memory": data augmentation and attention over an episodic memory
# (20 slots, filled by novelty under the frozen stage-1 network; needs
# --model.model.reachability_checkpoint). Compose on a base (configs/ppo/cpu.yaml or paper.yaml).
model:
  init_args:
    model:
      augment: true
      memory: episodic
