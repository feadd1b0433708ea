# The near-goal input (not in the paper; docs/log/2026-12-21-near-goal-input.md): the policy
# also reads a frozen near-goal detector's probability that the goal is within the success
# radius (configs/near_goal/cpu.yaml trains one: ~9 min of 2,400 steps on this VM after 10 min
# of rendering). Imitation labels STOP inside the radius, so a clone that reads it can learn
# to STOP where it is high. A fragment for both the clone and its fine-tuning, after
# configs/il/bearing_cpu.yaml (or configs/il/finetune_bearing_cpu.yaml):
#   python -m memnav.lit fit --config configs/il/cpu.yaml --config configs/ppo/variants/ep_memory.yaml \
#     --config configs/il/bearing_cpu.yaml --config configs/il/near_goal_input_cpu.yaml \
#     --model.model.near_goal_checkpoint NEAR_GOAL_BEST.ckpt --model.model.bearing_checkpoint ...
model:
  init_args:
    model:
      near_goal_checkpoint: runs/near_goal/near_goal.ckpt  # the near-goal stage's best checkpoint
