# The near-goal stage at CPU scale (not in the paper; memnav/lit/near_goal.py): a detector of
# "the goal is within the success radius" from a panorama and the goal's, for the STOP rule
# (`memnav.eval stop-rule --detector-checkpoint`, `--model.evaluation.stop_detector`). Its
# data are poses rendered around 8 goals in each of 400 procedural train-side houses (4 within
# 1 m, 3 at 1-3 m, 1 beyond; any heading), no expert needed:
#   python -m memnav.lit fit --config configs/near_goal/cpu.yaml \
#     --model.near_goal.stage1_checkpoint STAGE1.ckpt
# Measured: docs/log/2026-12-21-near-goal-detector.md (2026-12-21, e006d9b).
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: -1
  max_time: "00:00:12:00"
  log_every_n_steps: 20
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: near_goal_cpu}
model:
  class_path: memnav.lit.near_goal.NearGoalModule
  init_args:
    near_goal:
      stage1_checkpoint: null  # a stage-1 checkpoint: its per-view CNN starts this one's
      views: 4
      size: 64
      input_size: null
      lr: 3.0e-04
      goals_per_batch: 8
      steps_per_epoch: 300
      train_scenes: procedural:1000-1399
      goals_per_scene: 8
      positives: 4
      hard: 3
      far: 1
      hard_max: 3.0
      radius: 1.0
      val_scenes: 8
      val_goals_per_scene: 8
      data_root: runs/near_goal_data
      render_workers: 2
      seed: 0
checkpoint:
  monitor: val_auc
  mode: max
  save_last: true
  filename: best-{epoch}-{val_auc:.3f}
