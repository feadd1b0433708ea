# data_aug_all_bins_cpu.yaml with one change in PPO: the update reads the features of the
# augmentation draw the agent acted on (model.augment_replay) instead of a fresh draw. With a
# fresh draw PPO's probability ratio moves before any weight does: that recipe's fine-tuning
# logged approx. KL 0.10 and 39 % of samples clipped at actor learning rate 0 (its critic
# warm-up). Same clone (its stages up to imitation are shared), same 53,760 env steps.
defaults: [data_aug_all_bins_cpu]
description: + data augmentation, near-goal input, clone on all four bins, PPO on the act-time augmentation draw (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
additions: [imitation + DAgger, goal-bearing network, near-goal detector, fine-tuning on hard episodes with a failed-STOP cost, PPO on the act-time augmentation draw]
stages:
  finetune:
    overrides: {model.model.augment_replay: true}
