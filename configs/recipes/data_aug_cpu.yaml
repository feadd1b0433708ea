# The "+ data augmentation" row of docs/results.md at CPU scale: the RL baseline's recipe
# (rl_baseline_cpu.yaml) with configs/ppo/variants/data_aug.yaml. The best CPU policy, so it
# is also scored with sliding off (Habitat's allow_sliding=False) on the same 400 test
# episodes (issue 46, item 4), and on val128 before and after PPO.
defaults: [rl_baseline_cpu]
description: + data augmentation, near-goal input (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
vars: {variant: data_aug, augment: true}
stages:
  test_nosliding: {kind: test, of: finetune, protocol: test400_nosliding, shards: 2}
  clone_val: {kind: test, of: imitation, protocol: val128, shards: 2}  # what PPO adds, on val
  finetune_val: {kind: test, of: finetune, protocol: val128, shards: 2}
report:
  table: {"${variant}, sliding off": test_nosliding.episodes, "${variant} clone, val128": clone_val.episodes,
          "${variant} fine-tuned, val128": finetune_val.episodes}
