# A quick test protocol: 4 test houses x 12 episodes, all four bins, 500 steps (the old
# default of the CPU experiment script).
split: test
scenes: 4
episodes_per_scene: 12
difficulties: [easy, medium, hard, extra]
max_steps: 500
seed: 0
