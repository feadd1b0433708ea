# data_aug_all_bins_replay_cpu.yaml's policy (every stage up to finetune shared) evaluated
# with the STOP veto of data_aug_all_bins_replay_deep_stop25_veto_cpu.yaml: a STOP where the
# near-goal detector's probability is under 0.9 is refused (the policy's most likely other
# action is taken instead). This policy's short stops on val128 sat at a median probability
# of 0.90-0.93 against 0.97 at its successes: the veto's reference on a policy whose short
# stops are the detector's own confusions. Test-time only. Tune on val128 first.
defaults: [data_aug_all_bins_replay_cpu]
description: + data augmentation, near-goal input, clone on all four bins, PPO on the act-time augmentation draw, STOP vetoed under p(near) 0.9 (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
additions: [imitation + DAgger, goal-bearing network, near-goal detector, fine-tuning on hard episodes with a failed-STOP cost, PPO on the act-time augmentation draw, STOP veto by the near-goal detector]
vars: {veto_below: 0.9}
stages:
  clone_val: null  # the clone's (no veto): data_aug_all_bins_replay_cpu's
  clone_test: null
  finetune_val: {inputs: {veto_detector: near_goal.best}, options: {veto_below: "${veto_below}"}}
  test: {inputs: {veto_detector: near_goal.best}, options: {veto_below: "${veto_below}"}}
report:
  table: {"${variant} clone, val128": null, "${variant} clone": null}
