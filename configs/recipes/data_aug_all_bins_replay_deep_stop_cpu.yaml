# data_aug_all_bins_replay_cpu.yaml with one change in the clone: the expert STOPs under 0.4 m
# of the goal instead of 0.8 m (task.expert_stop_fraction; not in the paper). The base's
# policies end 26-29 % of the val128 episodes (seeds 0, 1) with a STOP short of the goal, half
# of them within 1.7-2.0 m, where the near-goal detector's probability (median 0.90-0.93) is
# barely below its value at the successful stops (0.97): a clone taught to stop at the
# radius's edge errs past it. Taught to walk on to 0.4 m, its errors may stay inside 1 m.
# A new expert collection (1,200 episodes of all four bins, ~5 min) and clone; the goal
# networks are the base's stages.
defaults: [data_aug_all_bins_replay_cpu]
description: + data augmentation, near-goal input, clone on all four bins with the expert stopping under 0.4 m, PPO on the act-time augmentation draw (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
additions: [imitation + DAgger with the expert stopping under 0.4 m, goal-bearing network, near-goal detector, fine-tuning on hard episodes with a failed-STOP cost, PPO on the act-time augmentation draw]
stages:
  imitation:
    overrides: {model.task.expert_stop_fraction: 0.4}
