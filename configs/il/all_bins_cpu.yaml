# Behaviour cloning on the expert data at scale (configs/recipes/expert_data_cpu.yaml; not in
# the paper): the first 1,200 of its 10,000 episodes of all four bins (step limit 200, stored
# as PNG in 800,000 rows), 1,500 optimiser steps after the expert's round (~40 passes over
# 1,200 episodes) and 1,500 more after one DAgger round of 300 episodes of all four bins. A
# fragment after configs/il/bearing_cpu.yaml and configs/il/near_goal_input_cpu.yaml; the
# recipe gives model.imitation.data_root (the perception stage's). The collection settings
# below are the dataset's: change one and the clone collects a new dataset.
trainer:
  max_time: "00:00:40:00"
model:
  init_args:
    imitation:
      episodes: 1200
      collect_workers: 2
      frame_storage: png
      max_frames: 800000
      dagger_rounds: 1
      dagger_episodes: 300
      steps_per_round: 1500
    task:
      episodes_per_scene: 6
      difficulties: [easy, medium, hard, extra]
      max_steps: 200
