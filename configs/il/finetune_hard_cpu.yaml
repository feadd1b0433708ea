# PPO fine-tuning where the test is (not in the paper; docs/log/2026-12-19-finetune-hard.md): a
# fragment after configs/il/finetune_bearing_cpu.yaml. The bearing recipe's fine-tuning sees easy
# and medium episodes of at most 100 steps, and its clones stop short: on 128 val episodes the
# seed-2 memory policy stopped far from the goal in 63 % of them (6.5 m left on hard) and
# succeeded on no hard episode. Here PPO also sees hard episodes, has 250 steps for them, and a
# STOP outside the success radius costs 0.5 (the paper's reward has no such term). Same clone,
# same 14 minutes, those val episodes: easy 40.6 -> 56.2 %, medium 25.0 -> 25.0 %, hard 0 ->
# 12.5 %; a cost of 1 gave 43.8 / 21.9 / 18.8 % (easy + medium + hard 28.1 % against 31.2 %),
# and no cost 56.2 / 15.6 / 0 %. On the 400 test episodes (2026-12-20, a5ec178) the cost of 0.5
# scores easy 51.0 %, medium 21.2 %, hard 9.4 %; the cost of 1 43.3 / 32.7 / 5.2 % (both
# 27.6 % on easy + medium + hard). The failures move from stopping short to the step limit.
#   python -m memnav.recipes run rl_baseline_cpu   (its finetune stage)
model:
  init_args:
    task:
      difficulties: [easy, medium, hard]
      max_steps: 250
      failed_stop_reward: -0.5
