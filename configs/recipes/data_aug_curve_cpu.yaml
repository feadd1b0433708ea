# Augmentation alone, the reference of the paper's variant (issue 46, item 3): the "+ data
# augmentation" row's recipe (data_aug_cpu.yaml: its goal-bearing and near-goal stages, its
# 1,200 easy and medium expert episodes and two DAgger rounds) with twice the rows' PPO env
# steps (107,520) and the learning curve on 48 val episodes after each DAgger round and
# every 84 PPO updates (configs/il/val_curve_cpu.yaml, configs/ppo/val_curve_cpu.yaml;
# `python -m memnav.eval learning`). ep_memory_aug_curve_cpu.yaml is the same with episodic
# memory; run both on the same seeds and pair them on the 400 test episodes. On the rows'
# stages rather than the expert data at scale's: there the row's recipe scored 13.5 % on
# test400 against 37.8 % (docs/log/2026-12-24-expert-data-at-scale.md). PPO updates on the
# act-time augmentation draw (model.augment_replay) in both: with a fresh draw the ratio moved
# before any weight did (docs/log/2026-12-25-augmentation-replay.md), a noise that would fall
# on the two variants unequally.
defaults: [data_aug_cpu]
description: + data augmentation, near-goal input, 2x PPO on the act-time augmentation draw, learning curves (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
additions: [imitation + DAgger, goal-bearing network, near-goal detector, fine-tuning on hard episodes with a failed-STOP cost, PPO on the act-time augmentation draw]
vars: {ppo_steps: 107520}  # PPO's env steps: twice the rows'
seeds: [0, 1, 2]
stages:
  imitation:
    defaults: [configs/il/cpu.yaml, "configs/ppo/variants/${variant}.yaml", configs/il/bearing_cpu.yaml,
               configs/il/near_goal_input_cpu.yaml, configs/il/val_curve_cpu.yaml]
  finetune:
    defaults: [configs/ppo/cpu.yaml, "configs/ppo/variants/${variant}.yaml", configs/il/finetune_cpu.yaml,
               configs/il/finetune_bearing_cpu.yaml, configs/il/finetune_hard_cpu.yaml,
               configs/il/near_goal_input_cpu.yaml, configs/ppo/val_curve_cpu.yaml]
    overrides: {model.ppo.max_env_steps: "${ppo_steps}", trainer.val_check_interval: 84,
                trainer.max_time: "00:02:30:00", model.model.augment_replay: true}
  clone_val: null  # the curve's points score the clone and the fine-tuning on val
  finetune_val: null
  test_nosliding: null
  baselines: null  # the rows' (docs/episodes/)
  blind: null
report:
  table: {"${variant}, sliding off": null, "${variant} clone, val128": null,
          "${variant} fine-tuned, val128": null, random: null, forward: null, oracle: null,
          sptm: null, bearing walker: null}
