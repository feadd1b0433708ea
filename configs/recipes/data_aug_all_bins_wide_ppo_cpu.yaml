# data_aug_all_bins_cpu.yaml with PPO on the clone's own distribution: the same clone (its stages
# up to imitation are shared), fine-tuned on all four bins with a step limit of 500
# (configs/il/finetune_all_bins_cpu.yaml) instead of easy to hard with 250. Same 53,760 env steps.
# It asks whether PPO erodes the clone's hard + extra episodes because it never trains on them.
defaults: [data_aug_all_bins_cpu]
description: + data augmentation, near-goal input, clone and fine-tuning on all four bins (CPU; imitation, goal bearing, near-goal detector, fine-tuning on four bins)
additions: [imitation + DAgger, goal-bearing network, near-goal detector, fine-tuning on all four bins with a failed-STOP cost]
stages:
  finetune:
    defaults: [configs/ppo/cpu.yaml, "configs/ppo/variants/${variant}.yaml", configs/il/finetune_cpu.yaml,
               configs/il/finetune_bearing_cpu.yaml, configs/il/finetune_hard_cpu.yaml,
               configs/il/near_goal_input_cpu.yaml, configs/il/finetune_all_bins_cpu.yaml]
