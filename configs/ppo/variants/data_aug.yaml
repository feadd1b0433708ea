# The paper's "+ data augmentation": per-view random crop + colour jitter at act and update
# time. Compose on a base: --config configs/ppo/cpu.yaml --config configs/ppo/variants/data_aug.yaml
model:
  init_args:
    model:
      augment: true
