# The goal-perception stage at CPU scale (not in the paper; memnav/lit/perception.py): one
# network for the goal's bearing, its distance and "within the success radius", replacing the
# goal-bearing network (configs/bearing/cpu.yaml) and the near-goal detector
# (configs/near_goal/cpu.yaml). It trains on round 0 of the imitation stage's expert dataset
# (the same task, camera, workers and seed as configs/il/bearing_cpu.yaml, so the imitation run
# that follows reads these episodes from disk and collects only the rest), starting from stage
# 1's per-view CNN, and a policy reads it as both model.bearing_checkpoint and
# model.near_goal_checkpoint:
#   python -m memnav.lit fit --config configs/perception/cpu.yaml --model.perception.stage1_checkpoint STAGE1.ckpt
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: -1
  max_time: "00:00:06:00"
  log_every_n_steps: 20
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: perception_cpu}
model:
  class_path: memnav.lit.perception.PerceptionModule
  init_args:
    perception:
      stage1_checkpoint: null  # a stage-1 checkpoint: its per-view CNN starts this one's
      frozen: false
      views: 4
      size: 64
      input_size: 32  # views downsampled inside the network: ~2.6x cheaper steps
      hidden: 512
      lr: 3.0e-04
      batch_size: 32
      steps_per_epoch: 300
      episodes: 400  # of the imitation stage's 1,200: the rest it collects itself
      collect_workers: 4
      data_root: runs/expert_data
      max_frames: 100000
      seed: 0
      val_scenes: 4
      val_episodes_per_scene: 10
      val_frames: 600
      radius: 1.0
      near_weight: 1.0
      near_share: 0.25
      near_val_scenes: 8
      near_val_goals: 8
      near_data_root: runs/near_goal_data
      render_workers: 2
    task:
      train_scenes: 240
      episodes_per_scene: 5
      difficulties: [easy, medium]
      max_steps: 100
checkpoint:
  monitor: val_bearing_deg
  mode: min
  save_last: true
  filename: best-{epoch}-{val_bearing_deg:.1f}
