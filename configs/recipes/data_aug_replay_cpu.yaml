# The "+ data augmentation" row's recipe (data_aug_cpu.yaml) with one change in PPO: the update
# reads the features of the augmentation draw the agent acted on (model.augment_replay) instead
# of a fresh draw, which moved PPO's ratio before any weight did (approx. KL 0.10, 39 % of
# samples clipped at actor learning rate 0; docs/log/2026-12-25-augmentation-replay.md). The
# clone and the goal networks are the row's stages (same keys).
defaults: [data_aug_cpu]
description: + data augmentation, near-goal input, PPO on the act-time augmentation draw (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
additions: [imitation + DAgger, goal-bearing network, near-goal detector, fine-tuning on hard episodes with a failed-STOP cost, PPO on the act-time augmentation draw]
stages:
  finetune:
    overrides: {model.model.augment_replay: true}
  test_nosliding: null
  baselines: null  # the rows' (docs/episodes/)
  blind: null
report:
  table: {"${variant}, sliding off": null, random: null, forward: null, oracle: null, sptm: null,
          bearing walker: null}
