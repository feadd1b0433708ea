# Stage 2 of the embedded main job (`python -m memnav.lit fit` with no arguments): PPO
# fine-tuning of the imitation stage's episodic-memory policy (set by the main job as
# init_checkpoint; not in the paper, which trains from scratch), with PIRLNav's critic warm-up
# (only the critic learns for the first updates, then the actor's learning rate ramps up), for
# a fixed time on the same training houses and episodes as the imitation stage. The agent's
# options must match the imitation stage's (memnav/lit/default_il.yaml); the options not set
# here keep their defaults (memnav/lit/options.py, memnav/models/agent.py). Embedded here:
# configs/ is not installed with the package.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_steps: -1
  max_time: "00:00:02:00"
  log_every_n_steps: 5
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: ppo_ep_memory_cpu}
model:
  class_path: memnav.lit.ppo.PPOModule
  init_args:
    init_checkpoint: null  # set by the main job to the imitation stage's last checkpoint
    model:
      backbone: small
      size: 64
      views: 4
      hidden: 256
      head_hidden: 256
      memory: episodic
      reachability_checkpoint: null  # set by the main job to stage 1's best checkpoint
      encoder_checkpoint: null  # the same
      freeze_encoder: true
      augment: false
      goal_reachability: true
      view_similarity: true
    ppo:
      num_envs: 4
      rollout_steps: 64
      ppo_epochs: 2
      num_minibatches: 2
      lr: 1.0e-04
      env_seed: 500000  # episodes the imitation rounds never saw
      critic_warmup_updates: 6
      actor_warmup_updates: 6
      max_env_steps: null
    task:
      train_scenes: 12
      episodes_per_scene: 40
      difficulties: [easy, medium]
      max_steps: 100
checkpoint:
  every_n_train_steps: 200
  save_last: true
