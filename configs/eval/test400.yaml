# The test protocol of docs/results.md: the first 8 test-split houses x 50 consecutive
# episodes each, difficulty bins round robin (easy, medium, hard, extra: 100 each), 500 steps,
# episode stream seed 0 (every method and seed sees the same 400 episodes).
split: test
scenes: 8
episodes_per_scene: 50
difficulties: [easy, medium, hard, extra]
max_steps: 500
seed: 0
