# data_aug_all_bins_replay_cpu.yaml with one change: PPO's learning rate 3e-4 instead of 1e-4.
# On the act-time draw the updates are small (approx. KL <= 0.002 through that recipe's run,
# against 0.10 of draw noise with a fresh draw), so the step size the fresh draw needed as a
# damper may now be too short. Same clone and goal networks (stages up to imitation shared),
# same 53,760 env steps. Tuned on val128 (finetune_val) before any test.
defaults: [data_aug_all_bins_replay_cpu]
description: + data augmentation, near-goal input, clone on all four bins, PPO on the act-time augmentation draw at learning rate 3e-4 (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
stages:
  finetune:
    overrides: {model.ppo.lr: 3.0e-4}
