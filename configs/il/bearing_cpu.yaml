# The bearing recipe at CPU scale (not in the paper; docs/imitation.md, seventh session): the
# policy also reads a frozen goal-bearing network's prediction of where the goal lies, and
# clones 10,000 expert episodes of 240 houses with two DAgger rounds. A fragment after the CPU
# base and a variant:
#   python scripts/probe_goal_bearing.py STAGE1.ckpt --train runs/expert_data/<key> \
#     --val <a val-house expert dataset> --minutes 57 --save runs/bearing/bearing.pt
#   python -m memnav.lit fit --config configs/il/cpu.yaml --config configs/ppo/variants/rl_baseline.yaml \
#     --config configs/il/bearing_cpu.yaml \
#     --model.model.reachability_checkpoint STAGE1.ckpt --model.model.encoder_checkpoint STAGE1.ckpt
# The expert dataset is collected by the first such run (~45 min); the probe trains on its
# round 0 (collect it first with --model.imitation.dagger_rounds 0, or train the probe on any
# expert dataset of training houses). Measured: 30.2 % [21.9, 40.0] on 96 val episodes, the
# best blind walker 9.4 % [5.0, 16.9] (one run; docs/imitation.md). Then PPO fine-tuning, the
# agent's options as here (57.3 % val, 58.3 % test after 14 minutes):
#   python -m memnav.lit fit --config memnav/lit/default_ppo.yaml --model.init_checkpoint IL_LAST.ckpt \
#     --model.model.reachability_checkpoint STAGE1.ckpt --model.model.encoder_checkpoint STAGE1.ckpt \
#     --model.model.memory none --model.model.goal_fusion true \
#     --model.model.bearing_checkpoint runs/bearing/bearing.pt --model.task.train_scenes 240 \
#     --model.task.episodes_per_scene 5 --trainer.max_time 00:00:14:00
trainer:
  max_time: "00:01:00:00"
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: il_bearing_cpu}
model:
  init_args:
    model:
      hidden: 256
      head_hidden: 256
      goal_fusion: true
      bearing_checkpoint: runs/bearing/bearing.pt  # scripts/probe_goal_bearing.py --save
    imitation:
      episodes: 10000
      dagger_rounds: 2
      dagger_episodes: 1000
      beta: 0.5
      epochs_per_round: 8
      stop_weight: 3.0
      prev_action_dropout: 0.5
      max_frames: 280000
      val_episodes: 0
    task:
      train_scenes: 240
      episodes_per_scene: 42
      max_steps: 100
      goals_per_start: 10  # as measured (it reused a dataset collected at 10)
