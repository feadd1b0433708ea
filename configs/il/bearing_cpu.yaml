# The bearing recipe at CPU scale (not in the paper; docs/log/2026-12-17-bearing-clone.md and
# docs/log/2026-12-17-bearing-recipe.md): the policy also reads a frozen goal-bearing
# network's prediction of where the goal lies (configs/bearing/cpu.yaml, which collects this
# recipe's 1,200 expert episodes of 240 houses first), and clones them with two DAgger rounds.
# A fragment after the CPU base and a variant:
#   python -m memnav.lit fit --config configs/bearing/cpu.yaml --model.bearing.stage1_checkpoint STAGE1.ckpt
#   python -m memnav.lit fit --config configs/il/cpu.yaml --config configs/ppo/variants/rl_baseline.yaml \
#     --config configs/il/bearing_cpu.yaml --model.model.bearing_checkpoint BEARING_BEST.ckpt \
#     --model.model.reachability_checkpoint STAGE1.ckpt --model.model.encoder_checkpoint STAGE1.ckpt
# then configs/il/finetune_bearing_cpu.yaml (14 min of PPO). `python -m
# memnav.recipes run rl_baseline_cpu` (and the other *_cpu recipes) runs all of it. Measured on a
# 2-core VM (57 env steps/s in `python -m memnav.bench env`): collection 16 min, the bearing
# stage 10 min, this stage 24 min (its DAgger rounds 11 min), PPO 14 min; see
# docs/log/2026-12-17-bearing-recipe.md for its val and test success. The 10,000-episode version
# of 2026-12-17 (c7fa54b, docs/log/2026-12-17-bearing-clone.md) is these options
# with imitation.episodes 10000, dagger_episodes 1000, max_frames 280000, episodes_per_scene 42
# and goals_per_start 10 (its bearing network: 57 min of the flat head at 64^2).
trainer:
  max_time: "00:00:40:00"
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: il_bearing_cpu}
model:
  init_args:
    model:
      hidden: 256
      head_hidden: 256
      goal_fusion: true
      bearing_checkpoint: runs/bearing/bearing.pt  # the goal-bearing stage's best checkpoint
    imitation:
      episodes: 1200
      dagger_rounds: 2
      dagger_episodes: 300
      beta: 0.5
      epochs_per_round: 8
      stop_weight: 3.0
      prev_action_dropout: 0.5
      max_frames: 100000
      val_episodes: 0
    task:
      train_scenes: 240
      episodes_per_scene: 5
      max_steps: 100
