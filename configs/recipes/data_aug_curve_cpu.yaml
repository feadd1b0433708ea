# Augmentation alone, the reference of the paper's variant (issue 46, item 3): the recipe of
# data_aug_scale_cpu.yaml with twice the rows' PPO env steps (107,520) and the learning
# curve on 48 val episodes after each DAgger round and every 84 PPO updates
# (configs/il/val_curve_cpu.yaml, configs/ppo/val_curve_cpu.yaml; `python -m memnav.eval
# learning`). ep_memory_aug_curve_cpu.yaml is the same with episodic memory; run both on the
# same seeds and pair them on the 400 test episodes.
defaults: [data_aug_scale_cpu]
description: + data augmentation, near-goal input, expert data at scale, 2x PPO, learning curves (CPU)
vars: {ppo_steps: 107520}
seeds: [0, 1, 2]
stages:
  imitation:
    defaults: [configs/il/cpu.yaml, "configs/ppo/variants/${variant}.yaml", configs/il/bearing_cpu.yaml,
               configs/il/near_goal_input_cpu.yaml, configs/il/all_bins_cpu.yaml,
               configs/il/val_curve_cpu.yaml]
  finetune:
    defaults: [configs/ppo/cpu.yaml, "configs/ppo/variants/${variant}.yaml", configs/il/finetune_cpu.yaml,
               configs/il/finetune_bearing_cpu.yaml, configs/il/finetune_hard_cpu.yaml,
               configs/il/near_goal_input_cpu.yaml, configs/ppo/val_curve_cpu.yaml]
    overrides: {trainer.val_check_interval: 84, trainer.max_time: "00:02:30:00"}
  clone_val: null  # the curve's points score the clone and the fine-tuning on val
  finetune_val: null
  test_nosliding: null
report:
  table: {"${variant}, sliding off": null, "${variant} clone, val128": null,
          "${variant} fine-tuned, val128": null}
