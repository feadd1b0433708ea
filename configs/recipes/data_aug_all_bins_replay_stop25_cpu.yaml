# data_aug_all_bins_replay_cpu.yaml with one change: a STOP outside the success radius costs
# 0.25 instead of 0.5 in fine-tuning. With the exact ratio the cost of 0.5 made the rows' clone
# hardly stop (val128: stopped short 16 -> 3 %, step limit 55 -> 69 % on test400); a smaller cost
# may keep the near misses it converts without the walks past the goal. Same clone and goal
# networks (stages up to imitation shared), same 53,760 env steps. Tuned on val128 first.
defaults: [data_aug_all_bins_replay_cpu]
description: + data augmentation, near-goal input, clone on all four bins, PPO on the act-time augmentation draw with a failed-STOP cost of 0.25 (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
stages:
  finetune:
    overrides: {model.task.failed_stop_reward: -0.25}
