# The goal-bearing stage at CPU scale (not in the paper; memnav/lit/bearing.py): a network that
# says where the goal lies (bearing and distance) from a panorama and the goal's, for a policy
# to read as model.bearing_checkpoint. It trains on round 0 of the bearing imitation recipe's
# expert dataset (configs/il/bearing_cpu.yaml: the same task, camera, workers and seed, so the
# imitation run that follows reuses these 10,000 episodes from disk), starting from stage 1's
# per-view CNN:
#   python -m memnav.lit fit --config configs/bearing/cpu.yaml --model.bearing.stage1_checkpoint STAGE1.ckpt
#   python -m memnav.lit fit --config configs/il/cpu.yaml --config configs/ppo/variants/rl_baseline.yaml \
#     --config configs/il/bearing_cpu.yaml --model.model.bearing_checkpoint BEARING_BEST.ckpt ...
# Measured with scripts/probe_goal_bearing.py on that dataset (the same training): 57 min gave
# a median bearing error of 19.3 degrees on val houses, the side right at 85 % of episode
# starts (docs/imitation.md). The collection takes ~45 min on 2 cores.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: -1
  max_time: "00:01:00:00"
  log_every_n_steps: 20
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: bearing_cpu}
model:
  class_path: memnav.lit.bearing.BearingModule
  init_args:
    bearing:
      stage1_checkpoint: null  # a stage-1 checkpoint: its per-view CNN starts this one's
      frozen: false
      views: 4
      size: 64
      lr: 3.0e-04
      batch_size: 32
      steps_per_epoch: 2000
      episodes: 10000  # configs/il/bearing_cpu.yaml's imitation.episodes
      collect_workers: 4
      data_root: runs/expert_data
      max_frames: 280000
      seed: 0
      val_scenes: 12
      val_episodes_per_scene: 25
      val_frames: 3000
    task:
      train_scenes: 240
      episodes_per_scene: 42
      difficulties: [easy, medium]
      goals_per_start: 10
      max_steps: 100
checkpoint:
  monitor: val_bearing_deg
  mode: min
  save_last: true
  filename: best-{epoch}-{val_bearing_deg:.1f}
