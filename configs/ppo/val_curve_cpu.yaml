# The learning curve's fine-tuning points (issue 46, item 5; `python -m memnav.eval
# learning`): every 42 PPO updates (10,752 env steps: five passes in 53,760), greedy success
# on the 48 val episodes of configs/il/val_curve_cpu.yaml, into the run's val_curve.json.
# A pass leaves training's random streams as it found them, so the run trains as it would
# without the passes. A fragment after the fine-tuning's others.
trainer:
  val_check_interval: 42  # training batches; one batch is one PPO update
  check_val_every_n_epoch: null  # the update stream is one endless epoch
model:
  init_args:
    evaluation:
      scenes: 4
      episodes_per_scene: 12
      difficulties: [easy, medium, hard, extra]
      seed: 0
      max_steps: 500
      during_fit: true
