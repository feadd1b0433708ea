# The RL baseline row of docs/results.md at CPU scale, through the recipe the paper does not
# have (docs/imitation.md): stage 1 -> goal bearing -> near-goal detector -> behaviour cloning
# of the shortest-path expert with two DAgger rounds -> PPO fine-tuning on easy to hard
# episodes (53,760 env steps, a failed STOP costs 0.5) -> the 400 test episodes, with the
# baselines and blind walkers on the same episodes. The other CPU rows extend this recipe with
# another variant. Before 2026-12-22: RECIPE=bearing FINETUNE=hard NEAR_GOAL=1
# PPO_ENV_STEPS=53760 TEST_SCENES=8 TEST_EPISODES=50 scripts/cpu_experiments.sh S1 100 SEED
# (commit 0859fcb), with S1 the main job's stage 1.
description: RL baseline, near-goal input (CPU; imitation, goal bearing, near-goal detector, hard fine-tuning)
additions: [imitation + DAgger, goal-bearing network, near-goal detector, fine-tuning on hard episodes with a failed-STOP cost]
vars:
  variant: rl_baseline
  augment: false   # the clone caches frozen features: no augmentation unless the variant is about it
seeds: [0, 1, 2]
stages:
  stage1:  # the main job's stage 1 (val acc ~0.73), shared by every seed
    kind: fit
    defaults: [configs/reachability_cpu.yaml]
    overrides: {trainer.max_epochs: 2}
    seeded: false
  bearing:  # shared by every seed, as in the runs of docs/results.md
    kind: fit
    defaults: [configs/bearing/cpu.yaml]
    overrides: {model.bearing.data_root: "${out}/expert_data"}
    inputs: {model.bearing.stage1_checkpoint: stage1.best}
    seeded: false
  near_goal:
    kind: fit
    defaults: [configs/near_goal/cpu.yaml]
    overrides: {trainer.max_steps: 2400, trainer.max_time: "00:00:45:00",
                model.near_goal.data_root: "${out}/near_goal_data"}
    inputs: {model.near_goal.stage1_checkpoint: stage1.best}
    seeded: false
  imitation:
    kind: fit
    defaults: [configs/il/cpu.yaml, "configs/ppo/variants/${variant}.yaml", configs/il/bearing_cpu.yaml,
               configs/il/near_goal_input_cpu.yaml]
    overrides: {model.model.augment: "${augment}", model.imitation.data_root: "${out}/expert_data"}
    inputs:
      model.model.reachability_checkpoint: stage1.best
      model.model.encoder_checkpoint: stage1.best
      model.model.bearing_checkpoint: bearing.best
      model.model.near_goal_checkpoint: near_goal.best
  finetune:
    kind: fit
    defaults: [configs/ppo/cpu.yaml, "configs/ppo/variants/${variant}.yaml", configs/il/finetune_cpu.yaml,
               configs/il/finetune_bearing_cpu.yaml, configs/il/finetune_hard_cpu.yaml,
               configs/il/near_goal_input_cpu.yaml]
    overrides: {model.model.augment: "${augment}", trainer.max_steps: -1, trainer.max_time: "00:01:40:00",
                model.ppo.max_env_steps: 53760,
                model.ppo.policy_lag: 0}  # the committed rows were made with the sequential sampler
    inputs:
      model.init_checkpoint: imitation.last
      model.model.reachability_checkpoint: stage1.best
      model.model.encoder_checkpoint: stage1.best
      model.model.bearing_checkpoint: bearing.best
      model.model.near_goal_checkpoint: near_goal.best
  test:
    kind: test
    of: finetune
    protocol: test400
    shards: 2
  baselines:  # they do not depend on the seed: one copy serves every seed and row
    kind: baselines
    protocol: test400
    methods: [random, forward, oracle, sptm, bearing]
    options: {size: 64}
    inputs: {reachability-checkpoint: stage1.best, bearing-checkpoint: bearing.best}
    shards: 2
  blind:
    kind: blind
    protocol: test400
report:
  table: {"${variant}": test.episodes, random: baselines.random, forward: baselines.forward,
          oracle: baselines.oracle, sptm: baselines.sptm, bearing walker: baselines.bearing}
