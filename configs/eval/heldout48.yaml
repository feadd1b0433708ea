# The main job's held-out check: the first 6 test-split houses x 8 consecutive easy/medium
# episodes, 80 steps (the best blind walker is tuned on these very episodes).
split: test
scenes: 6
episodes_per_scene: 8
difficulties: [easy, medium]
max_steps: 80
seed: 0
