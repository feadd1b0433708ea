# data_aug_all_bins_replay_cpu.yaml with one change: twice the PPO env steps (107,520). On the
# act-time draw that recipe's rolling training success was still rising at its 53,760 steps
# (0.16 -> 0.43 over the last half); issue 46, item 3 asks for 2-4x today's PPO. Same clone
# and goal networks (stages up to imitation shared), same learning rate and failed-STOP cost.
# Tuned on val128 (finetune_val) before any test.
defaults: [data_aug_all_bins_replay_cpu]
description: + data augmentation, near-goal input, clone on all four bins, 2x PPO on the act-time augmentation draw (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
vars: {ppo_steps: 107520}  # PPO's env steps: twice the rows'
stages:
  finetune:
    overrides: {model.ppo.max_env_steps: "${ppo_steps}"}
