# The "+ data augmentation" row's recipe (data_aug_cpu.yaml) with one change: the clone learns
# from the expert data at scale's episodes of all four bins (configs/il/all_bins_cpu.yaml:
# 1,200 episodes, step limit 200, one DAgger round of 300, 1,500 steps a round) instead of
# 1,200 easy and medium ones. The goal-bearing network and near-goal detector stay the row's.
# It isolates what the data does from what the goal-perception network does in
# data_aug_scale_cpu.yaml (13.5 % on test400 against the row's 37.8 %; issue 46, item 2).
defaults: [data_aug_cpu]
description: + data augmentation, near-goal input, clone on all four bins (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
stages:
  imitation:
    defaults: [configs/il/cpu.yaml, "configs/ppo/variants/${variant}.yaml", configs/il/bearing_cpu.yaml,
               configs/il/near_goal_input_cpu.yaml, configs/il/all_bins_cpu.yaml]
  # the clone alone on the test split: on val128 it scored 25.0 % and PPO took it to 23.4 %
  clone_test: {kind: test, of: imitation, protocol: test400, shards: 2}
  test_nosliding: null
  baselines: null  # the rows' (docs/episodes/)
  blind: null
report:
  table: {"${variant}, sliding off": null, "${variant} clone": clone_test.episodes, random: null,
          forward: null, oracle: null, sptm: null, bearing walker: null}
