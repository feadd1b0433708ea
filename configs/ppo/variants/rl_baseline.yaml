# The paper's "RL baseline" is the base itself (no memory, no augmentation); this fragment
# only says so, so that the four variants are named alike:
#   --config configs/ppo/cpu.yaml --config configs/ppo/variants/rl_baseline.yaml
model:
  init_args:
    model:
      augment: false
      memory: none
