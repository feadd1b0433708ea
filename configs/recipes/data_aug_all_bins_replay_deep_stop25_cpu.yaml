# data_aug_all_bins_replay_deep_stop_cpu.yaml with one change in PPO: a STOP outside the
# success radius costs 0.25 instead of 0.5. The deep-stop clone (its expert stops under
# 0.4 m) was the best clone on val128 (30.5 %; stopped short 33.6 % against the base clone's
# 46.9 %), but PPO with the cost of 0.5 took it down to 28.1 % and sent 53 % of its episodes
# to the step limit: a clone that already stops less may need a smaller push to stop less.
# Same clone (its stages up to imitation shared), same 53,760 env steps. Tune on val128 first.
defaults: [data_aug_all_bins_replay_deep_stop_cpu]
description: + data augmentation, near-goal input, clone on all four bins with the expert stopping under 0.4 m, PPO on the act-time augmentation draw with a failed-STOP cost of 0.25 (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
stages:
  finetune:
    overrides: {model.task.failed_stop_reward: -0.25}
