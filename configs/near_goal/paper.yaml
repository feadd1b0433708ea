# The near-goal stage at paper scale (not in the paper): a fragment after
# configs/near_goal/cpu.yaml — stage 1's ResNet18 at 4 x 128^2 starts the detector, on a GPU.
trainer:
  accelerator: gpu
  devices: 1
  max_time: "00:06:00:00"
  log_every_n_steps: 50
model:
  init_args:
    near_goal:
      size: 128
      steps_per_epoch: 2000
      render_workers: 8
