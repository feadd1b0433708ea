# The goal-bearing stage at CPU scale (not in the paper; memnav/lit/bearing.py): a network that
# says where the goal lies (bearing and distance) from a panorama and the goal's, for a policy
# to read as model.bearing_checkpoint. It trains on round 0 of the bearing imitation recipe's
# expert dataset (configs/il/bearing_cpu.yaml: the same task, camera, workers and seed, so the
# imitation run that follows reuses these 1,200 episodes of 240 houses from disk), starting
# from stage 1's per-view CNN, on views downsampled to 32^2 with the rolled head:
#   python -m memnav.lit fit --config configs/bearing/cpu.yaml --model.bearing.stage1_checkpoint STAGE1.ckpt
#   python -m memnav.lit fit --config configs/il/cpu.yaml --config configs/ppo/variants/rl_baseline.yaml \
#     --config configs/il/bearing_cpu.yaml --model.model.bearing_checkpoint BEARING_BEST.ckpt ...
# Measured (docs/log/2026-12-17-bearing-recipe.md; a 2-core VM that runs `python -m
# memnav.bench env` at 57 env steps/s): the collection 16 min, then 10 min of training (2,874
# steps) to a median bearing error of 31.8 degrees on val houses. At 64^2 with the flat head the
# same 10 minutes sat at 50-56 degrees. The 19.3 degrees of 2026-12-17 (c7fa54b,
# docs/log/2026-12-17-bearing-clone.md) took 10,000 episodes and 57 min.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: -1
  max_time: "00:00:10:00"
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
      input_size: 32  # views downsampled inside the network: ~2.6x cheaper steps
      head: rolled  # turns its prediction with the views: no steps spent on the four rolls
      lr: 3.0e-04
      batch_size: 32
      steps_per_epoch: 500
      episodes: 1200  # configs/il/bearing_cpu.yaml's imitation.episodes
      collect_workers: 4
      data_root: runs/expert_data
      max_frames: 100000
      seed: 0
      val_scenes: 4
      val_episodes_per_scene: 10
      val_frames: 600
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
