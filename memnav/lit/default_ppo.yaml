# Stage 2 of the embedded main job (`python -m memnav.lit fit` with no arguments): the
# episodic-memory variant at CPU scale for a fixed time, on the stage-1 checkpoint just
# trained: the training options of configs/ppo/cpu.yaml + configs/ppo/variants/ep_memory.yaml,
# stopped after 5 minutes; the options not set here keep their defaults (memnav/lit/options.py,
# memnav/models/agent.py). Embedded here: configs/ is not installed with the package.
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
    model:
      backbone: small
      size: 64
      views: 4
      hidden: 512
      memory: episodic
      reachability_checkpoint: null  # set by the main job to stage 1's best checkpoint
      augment: true
    ppo:
      num_envs: 4
      rollout_steps: 64
      ppo_epochs: 2
      num_minibatches: 2
      lr: 2.5e-04
      max_env_steps: null
    task:
      train_scenes: 4
      episodes_per_scene: 100
      difficulties: [easy]
      max_steps: 500
checkpoint:
  every_n_train_steps: 200
  save_last: true
