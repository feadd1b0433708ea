# The episodes of val128 with Habitat's allow_sliding=False (issue 46): a blocked move does
# not happen (the pose stays, the collision flag is set) instead of sliding along the
# obstacle. The same 128 episodes; only the motion differs.
split: val
scenes: 8
episodes_per_scene: 16
difficulties: [easy, medium, hard, extra]
max_steps: 500
seed: 0
allow_sliding: false
