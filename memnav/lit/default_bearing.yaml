# The goal-bearing stage at the main job's scale (not in the paper; `pipeline(bearing=[...])` in
# memnav/lit/cli.py runs it between stage 1 and imitation; `python -m memnav.lit fit` with no
# arguments leaves it out: at this budget it did not pay, docs/log/2026-12-17-bearing-stage.md): a
# network that says where the goal lies, trained on the imitation stage's round-0 expert
# episodes (the same task, camera, workers and seed as memnav/lit/default_il.yaml: one
# collection serves both), from stage 1's per-view CNN (set as stage1_checkpoint).
# configs/bearing/cpu.yaml is the full CPU recipe. Embedded here: configs/ is not installed.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: -1
  max_time: "00:00:04:00"
  log_every_n_steps: 10
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: bearing_cpu}
model:
  class_path: memnav.lit.bearing.BearingModule
  init_args:
    bearing:
      stage1_checkpoint: null  # set by the main job to stage 1's best checkpoint
      views: 4
      size: 64
      lr: 3.0e-04
      batch_size: 32
      steps_per_epoch: 300
      episodes: 480  # default_il.yaml's imitation.episodes
      collect_workers: 4
      val_scenes: 4
      val_episodes_per_scene: 10
      val_frames: 600
    task:
      train_scenes: 12
      episodes_per_scene: 40
      difficulties: [easy, medium]
      max_steps: 100
checkpoint:
  monitor: val_bearing_deg
  mode: min
  save_last: true
  filename: best-{epoch}-{val_bearing_deg:.1f}
