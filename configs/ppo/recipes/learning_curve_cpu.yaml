# Issue 5's learning demonstration on a CPU (docs/log/2026-12-12-stage2-cpu.md), the
# "frozen-encoder recipe":
# PPO on 4 train houses, easy episodes, one hour, composed on the CPU base. The paper's policy
# and reward do not learn in an hour here (every variant tried settled on stopping at once or
# turning in place; docs/log/2026-12-12-stage2-cpu.md); this fragment changes what the short
# budget cannot afford (none of it is in the paper):
#  - task.progress_mode best: only a new closest approach to the goal pays (paper: every
#    decrease, so a policy that cannot navigate yet learns that moving costs and stops at once);
#  - model.goal_reachability: the policy also reads R(x_t, goal), the frozen stage-1 network's
#    "goal reachable from here" probability;
#  - model.aux_head + ppo.aux_coef 1: an auxiliary loss predicts, from the heads' input, the
#    shortest path's direction and the distance to the goal (privileged labels at training
#    time only, as in Ye et al. 2020's auxiliary tasks; the actor never reads them);
#  - model.encoder_checkpoint + freeze_encoder: the per-view encoder is stage 1's g, frozen
#    (paper: trained from scratch) -- place features from the start, and no CNN backward pass;
#  - model.stop_bias -2.5: an untrained policy stops with p = 0.027, not 1/4 (episodes ~40 steps);
#  - task.max_steps 100 (paper 500): easy episodes need ~10-30 steps, and with progress_mode
#    best a long episode pays for aimless wandering.
# Run (both checkpoints: the best of `python -m memnav.lit fit`'s stage 1):
#   python -m memnav.lit fit --config configs/ppo/cpu.yaml --config configs/ppo/recipes/learning_curve_cpu.yaml \
#     --model.model.encoder_checkpoint CKPT --model.model.reachability_checkpoint CKPT
trainer:
  max_steps: -1
  max_time: "00:01:00:00"
  log_every_n_steps: 4
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: ppo_learning_curve_cpu, flush_logs_every_n_steps: 20}
model:
  init_args:
    model:
      augment: false
      stop_bias: -2.5
      goal_reachability: true
      aux_head: true
      freeze_encoder: true
    ppo:
      aux_coef: 1.0
    task:
      max_steps: 100
      progress_mode: best
    evaluation:
      greedy: false  # with STOP's prior at -2.5 an argmax policy never stops: sample
