# PPO fine-tuning where the test is (not in the paper; docs/imitation.md, fourteenth session): a
# fragment after configs/il/finetune_bearing_cpu.yaml. The bearing recipe's fine-tuning sees easy
# and medium episodes of at most 100 steps, and its clones stop short: on 128 val episodes the
# seed-2 memory policy stopped far from the goal in 63 % of them (6.5 m left on hard) and
# succeeded on no hard episode. Here PPO also sees hard episodes, has 250 steps for them, and a
# STOP outside the success radius costs 1 (the paper's reward has no such term). Same clone,
# same 14 minutes: hard 0 % -> 18.8 % on those val episodes (paired 6 / 0), easy 40.6 -> 43.8 %,
# medium 25.0 -> 21.9 %; the failures move from stopping short to the step limit.
#   RECIPE=bearing FINETUNE=hard scripts/cpu_experiments.sh STAGE1.ckpt 14
model:
  init_args:
    task:
      difficulties: [easy, medium, hard]
      max_steps: 250
      failed_stop_reward: -1.0
