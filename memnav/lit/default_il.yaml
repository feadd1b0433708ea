# The imitation stage of the embedded main job (`python -m memnav.lit fit` with no arguments;
# not in the paper): the episodic-memory agent cloned from the shortest-path expert with one
# DAgger round, reading stage 1's frozen network (set by the main job as reachability_checkpoint
# and encoder_checkpoint). Sized to leave the 20-minute job room for stage 1, PPO fine-tuning and
# the held-out check; configs/il/cpu.yaml is the full CPU recipe. Embedded here: configs/ is not
# installed with the package.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: -1
  max_time: "00:00:09:00"  # a guard: the last checkpoint is what the fine-tuning starts from
  gradient_clip_val: 1.0
  log_every_n_steps: 5
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: il_ep_memory_cpu}
model:
  class_path: memnav.lit.imitation.ImitationModule
  init_args:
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
    imitation:
      episodes: 480
      dagger_rounds: 1
      dagger_episodes: 160
      epochs_per_round: 8
      batch_size: 32
      lr: 1.0e-03
      prev_action_dropout: 0.5
      collect_workers: 4
    task:
      train_scenes: 12
      episodes_per_scene: 40
      difficulties: [easy, medium]
      max_steps: 100
checkpoint:
  save_last: true
