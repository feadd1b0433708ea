# data_aug_all_bins_replay_deep_stop25_cpu.yaml's policy (every stage up to finetune shared)
# evaluated with a STOP veto: a STOP where the near-goal detector (its near_goal stage, the
# one the policy reads) gives the goal under 0.9 probability of being within the success
# radius is refused, and the policy's most likely other action is taken
# (memnav.eval.stop_rule.NearGoalVeto). On val128 this policy stopped short in 32.8 % of the
# episodes at a median detector probability of 0.81, against 0.97 at its successes
# (`python -m memnav.eval failures --detector-checkpoint`; docs/log/2026-12-25-seeds-and-curves.md).
# Test-time only: no training. Tune veto_below on val128 first.
defaults: [data_aug_all_bins_replay_deep_stop25_cpu]
description: + data augmentation, near-goal input, clone on all four bins with the expert stopping under 0.4 m, PPO on the act-time augmentation draw with a failed-STOP cost of 0.25, STOP vetoed under p(near) 0.9 (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
additions: [imitation + DAgger with the expert stopping under 0.4 m, goal-bearing network, near-goal detector, fine-tuning on hard episodes with a failed-STOP cost, PPO on the act-time augmentation draw, STOP veto by the near-goal detector]
vars: {veto_below: 0.9}
stages:
  clone_val: null  # the clone's (no veto): data_aug_all_bins_replay_deep_stop_cpu's
  clone_test: null
  finetune_val: {inputs: {veto_detector: near_goal.best}, options: {veto_below: "${veto_below}"}}
  test: {inputs: {veto_detector: near_goal.best}, options: {veto_below: "${veto_below}"}}
report:
  table: {"${variant} clone, val128": null, "${variant} clone": null}
