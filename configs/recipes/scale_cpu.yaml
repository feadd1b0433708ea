# The data-scaling curve of the expert data at scale (issue 46; not in the paper): clones on
# the first 1,200, 4,800 and 10,000 of expert_data_cpu's 10,000 episodes of all four bins,
# and sliding off for the 1,200-episode clone. Where the minutes go and what the data buys:
# docs/log/2026-12-24-expert-data-at-scale.md.
defaults: [expert_data_cpu]
description: expert data at scale, the data-scaling curve (CPU; 10,000 episodes of all four difficulties, goal perception)
additions: [imitation + DAgger, goal-perception network]
seeds: [0]
stages:
  # The data-scaling curve: the main job's clone (the RL-baseline policy reading stage 1's
  # frozen network and the perception network) on the first 1,200, 4,800 and 10,000 of these
  # episodes, at one training budget: 1,500 optimiser steps after the expert's round and after
  # one DAgger round of 300 episodes; each scored on the 128 val episodes (all four bins).
  clone1200: &clone
    kind: fit
    defaults: [configs/il/cpu.yaml, configs/ppo/variants/rl_baseline.yaml, configs/il/bearing_cpu.yaml,
               configs/il/near_goal_input_cpu.yaml, configs/il/all_bins_cpu.yaml]
    overrides: &clone_overrides
      model.imitation.data_root: "${out}/expert_data"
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
