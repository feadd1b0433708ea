# The learning curve's clone points (issue 46, item 5; `python -m memnav.eval learning`):
# after each DAgger round, greedy success on 48 val episodes (4 val houses x 12 in the bins'
# round robin, a 500-step limit, as the test protocols). A fragment after the clone's others;
# configs/ppo/val_curve_cpu.yaml scores the same 48 episodes during PPO fine-tuning. About
# 2 minutes a pass on the 2-core VM.
model:
  init_args:
    imitation:
      val_episodes: 48
    evaluation:
      scenes: 4
      episodes_per_scene: 12
      difficulties: [easy, medium, hard, extra]
      seed: 0
      max_steps: 500
