# Expert data at scale (issue 46; not in the paper): 10,000 expert episodes of the 240
# training houses over all four difficulties (6 a house visit: 2 easy, 2 medium, 1 hard,
# 1 extra; a 200-step limit the extra episodes fit), stored as lossless PNG
# (frame_storage: png) in 800,000 rows of 12 KiB: the dataset never takes more than 9.9 GB
# (ExpertDataset.disk_bound). Stage 1 is the main job's (configs/recipes/main.yaml); the
# goal-perception network trains on these episodes. Where the minutes go and what the data
# buys: docs/log/2026-12-24-expert-data-at-scale.md.
description: expert data at scale (CPU; 10,000 episodes of all four difficulties, goal perception)
additions: [imitation + DAgger, goal-perception network]
seeds: [0]
stages:
  stage1:  # the main job's stage 1 (its cache serves both)
    kind: fit
    defaults: [memnav/lit/default.yaml]
    overrides: {trainer.max_epochs: 2}
    seeded: false
  perception:
    kind: fit
    defaults: [configs/perception/cpu.yaml]
    overrides: {model.perception.episodes: 10000, model.perception.collect_workers: 2,
                model.perception.frame_storage: png, model.perception.max_frames: 800000,
                model.task.episodes_per_scene: 6,
                model.task.difficulties: [easy, medium, hard, extra], model.task.max_steps: 200,
                model.perception.near_train_goals: 2, model.perception.cosine_steps: 5500,
                model.perception.data_root: "${out}/expert_data",
                model.perception.near_data_root: "${out}/near_goal_data",
                trainer.max_time: "00:00:10:00"}
    inputs: {model.perception.stage1_checkpoint: stage1.best}
    seeded: false
  # The data-scaling curve: the main job's clone (the RL-baseline policy reading stage 1's
  # frozen network and the perception network) on the first 1,200, 4,800 and 10,000 of these
  # episodes, at one training budget: 1,500 optimiser steps after the expert's round and after
  # one DAgger round of 300 episodes; each scored on the 128 val episodes (all four bins).
  clone1200: &clone
    kind: fit
    defaults: [configs/il/cpu.yaml, configs/ppo/variants/rl_baseline.yaml, configs/il/bearing_cpu.yaml,
               configs/il/near_goal_input_cpu.yaml]
    overrides: &clone_overrides
      model.imitation.episodes: 1200
      model.imitation.data_root: "${out}/expert_data"
      model.imitation.collect_workers: 2
      model.imitation.frame_storage: png
      model.imitation.max_frames: 800000
      model.task.episodes_per_scene: 6
      model.task.difficulties: [easy, medium, hard, extra]
      model.task.max_steps: 200
      model.imitation.dagger_rounds: 1
      model.imitation.dagger_episodes: 300
      model.imitation.steps_per_round: 1500
      trainer.max_time: "00:00:40:00"
    inputs: &clone_inputs
      model.model.reachability_checkpoint: stage1.best
      model.model.encoder_checkpoint: stage1.best
      model.model.bearing_checkpoint: perception.best
      model.model.near_goal_checkpoint: perception.best
  clone4800:
    <<: *clone
    overrides: {<<: *clone_overrides, model.imitation.episodes: 4800}
  clone10000:
    <<: *clone
    overrides: {<<: *clone_overrides, model.imitation.episodes: 10000}
  val1200: &val
    kind: test
    of: clone1200
    protocol: val128
    shards: 2
  val4800: {<<: *val, of: clone4800}
  val10000: {<<: *val, of: clone10000}
  # The same clones at a budget that grows with the data: 40 passes over each round's
  # episodes (steps_per_round = 40 x episodes / batch 32), as the 1,200-episode clone had at
  # 1,500 steps; and the 10,000-episode clone at twice the fixed budget.
  clone4800_p40:
    <<: *clone
    overrides: {<<: *clone_overrides, model.imitation.episodes: 4800,
                model.imitation.steps_per_round: 6000, trainer.max_time: "00:01:20:00"}
  val4800_p40: {<<: *val, of: clone4800_p40}
  clone2400_p40:
    <<: *clone
    overrides: {<<: *clone_overrides, model.imitation.episodes: 2400,
                model.imitation.steps_per_round: 3000}
  val2400_p40: {<<: *val, of: clone2400_p40}
  clone10000_s3000:
    <<: *clone
    overrides: {<<: *clone_overrides, model.imitation.episodes: 10000,
                model.imitation.steps_per_round: 3000}
  val10000_s3000: {<<: *val, of: clone10000_s3000}
  # Sliding off (Habitat's allow_sliding=False) for the 1,200-episode clone, trained with it
  # on: the same val128 episodes.
  val1200_nosliding: {<<: *val, of: clone1200, protocol: val128_nosliding}
report:
  table: {"1,200 episodes": val1200.episodes, "4,800 episodes": val4800.episodes,
          "10,000 episodes": val10000.episodes,
          "2,400 episodes, 40 passes": val2400_p40.episodes,
          "4,800 episodes, 40 passes": val4800_p40.episodes,
          "10,000 episodes, 3,000 steps": val10000_s3000.episodes,
          "1,200 episodes, sliding off": val1200_nosliding.episodes}
