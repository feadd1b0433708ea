# The "+ data augmentation" row's recipe (data_aug_cpu.yaml) on the expert data at scale
# (expert_data_cpu.yaml; issue 46, items 2 and 4): the clone learns from 1,200 episodes of all
# four bins and a DAgger round of 300 of them (configs/il/all_bins_cpu.yaml) through the
# goal-perception network, which replaces the goal-bearing network and the near-goal
# detector; the PPO fine-tuning is the row's. Scored on val128 after the clone and after the
# fine-tuning (what PPO does on the same episodes), and on the 400 test episodes with sliding
# on and off (Habitat's allow_sliding=False, the same episodes). The baselines and blind
# walkers are the rows' (docs/episodes/). rl_baseline_scale_cpu.yaml extends it.
defaults: [expert_data_cpu, data_aug_cpu]
description: + data augmentation, near-goal input, on the expert data at scale (CPU; 10,000 episodes of all four bins, goal perception, imitation, hard fine-tuning)
additions: [imitation + DAgger, goal-perception network, fine-tuning on hard episodes with a failed-STOP cost]
vars: {ppo_steps: 53760}  # PPO's env steps (the rows')
stages:
  bearing: null     # the perception network gives the bearing and the near-goal probability
  near_goal: null
  imitation:
    defaults: [configs/il/cpu.yaml, "configs/ppo/variants/${variant}.yaml", configs/il/bearing_cpu.yaml,
               configs/il/near_goal_input_cpu.yaml, configs/il/all_bins_cpu.yaml]
    inputs: {model.model.bearing_checkpoint: perception.best,
             model.model.near_goal_checkpoint: perception.best}
  clone_val: {kind: test, of: imitation, protocol: val128, shards: 2}
  finetune:
    overrides: {model.ppo.max_env_steps: "${ppo_steps}"}
    inputs: {model.model.bearing_checkpoint: perception.best,
             model.model.near_goal_checkpoint: perception.best}
  finetune_val: {kind: test, of: finetune, protocol: val128, shards: 2}  # PPO's effect on val128
  test_nosliding: {kind: test, of: finetune, protocol: test400_nosliding, shards: 2}
  baselines: null
  blind: null
report:
  table: {"${variant}, sliding off": test_nosliding.episodes, "${variant} clone, val128": clone_val.episodes,
          "${variant} fine-tuned, val128": finetune_val.episodes,
          random: null, forward: null, oracle: null, sptm: null, bearing walker: null}
