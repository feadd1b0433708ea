# data_aug_all_bins_wide_ppo_cpu.yaml (PPO on all four bins, 500 steps) with one change: the
# update reads the act-time augmentation draw's features (model.augment_replay). With a fresh
# draw that fine-tuning scored 14.1 % on val128; on easy to hard with 250 steps the act-time
# draw lifted the same clone from 23.4 to 34.4 %. Same clone, same 53,760 env steps.
defaults: [data_aug_all_bins_wide_ppo_cpu]
description: + data augmentation, near-goal input, clone and fine-tuning on all four bins, PPO on the act-time augmentation draw (CPU; imitation, goal bearing, near-goal detector, fine-tuning on four bins)
additions: [imitation + DAgger, goal-bearing network, near-goal detector, fine-tuning on all four bins with a failed-STOP cost, PPO on the act-time augmentation draw]
stages:
  finetune:
    overrides: {model.model.augment_replay: true}
