# The tuning protocol: 8 val-split houses x 16 episodes, all four bins, 500 steps. Tune on
# this; report on test400.
split: val
scenes: 8
episodes_per_scene: 16
difficulties: [easy, medium, hard, extra]
max_steps: 500
seed: 0
