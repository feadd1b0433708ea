# Stage 2 of the embedded main job (`python -m memnav.lit fit` with no arguments): the
# episodic-memory variant at CPU scale for a fixed time, on the stage-1 checkpoint just trained.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_steps: -1
  max_time: "00:00:05:00"
  log_every_n_steps: 5
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: ppo_ep_memory_cpu}
model:
  class_path: memnav.lit.ppo.PPOModule
  init_args:
    backbone: small
    size: 64
    views: 4
    hidden: 512
    memory: episodic
    reachability_checkpoint: null  # a stage-1 checkpoint (memory variants need one)
    augment: true
    num_envs: 4
    rollout_steps: 64
    ppo_epochs: 2
    num_minibatches: 2
    lr: 2.5e-04
    train_scenes: 4
    episodes_per_scene: 100
    difficulties: [easy]
    max_steps: 500
    max_env_steps: null
checkpoint:
  every_n_train_steps: 200
  save_last: true
