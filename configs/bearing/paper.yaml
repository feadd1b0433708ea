# The goal-bearing stage at paper scale (not in the paper; memnav/lit/bearing.py): ResNet18 per
# view from stage 1's, 4 x 128^2, on round 0 of configs/il/paper.yaml's expert dataset (the same
# task, camera, workers, seed and DDP world size: the imitation runs that follow reuse it). Under
# DDP each rank collects and trains on its own share, as the imitation stage does.
#   python -m memnav.lit fit --config configs/bearing/paper.yaml --config configs/trainer/ddp.yaml \
#     --model.bearing.stage1_checkpoint STAGE1.ckpt
# or the whole recipe: python -m memnav.recipes run rl_baseline_paper --backend slurm.
seed_everything: 0
trainer:
  accelerator: gpu
  devices: 1
  max_epochs: 40
  log_every_n_steps: 50
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: bearing}
model:
  class_path: memnav.lit.bearing.BearingModule
  init_args:
    bearing:
      stage1_checkpoint: null  # stage 1's checkpoint (ResNet18 at this scale)
      frozen: false
      views: 4
      size: 128
      lr: 1.0e-04
      batch_size: 64
      steps_per_epoch: 2000
      episodes: 14400  # configs/il/paper.yaml's imitation.episodes
      collect_workers: 16
      data_root: runs/expert_data
      max_frames: 450000
      seed: 0
      val_scenes: 14
      val_episodes_per_scene: 20
      val_frames: 5000
    task:
      train_scenes: 72
      episodes_per_scene: 200
      difficulties: [easy, medium, hard]
      max_steps: 500
checkpoint:
  monitor: val_bearing_deg
  mode: min
  save_last: true
  filename: best-{epoch}-{val_bearing_deg:.1f}
