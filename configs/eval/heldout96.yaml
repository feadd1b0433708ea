# The main job's held-out check: 96 easy and medium episodes of 8 test-split houses
# (12 each), 80 steps, greedy (memnav.eval.heldout; the best blind walker on the same episodes).
split: test
scenes: 8
episodes_per_scene: 12
difficulties: [easy, medium]
max_steps: 80
seed: 0
