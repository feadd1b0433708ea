# The RL baseline row's recipe of docs/results.md (rl_baseline_cpu.yaml) at paper scale: stage 1
# and the goal-bearing network at ResNet18 / 4 x 128^2, the near-goal detector, behaviour cloning
# with DAgger (configs/il/paper.yaml), PPO fine-tuning on easy to hard episodes
# (configs/il/finetune_paper.yaml + the CPU recipe's hard fine-tuning), over DDP. Not run yet:
# no GPU cluster was available. --var nodes=N --var gpus=G size it.
description: RL baseline, near-goal input (paper scale; imitation, goal bearing, near-goal detector, hard fine-tuning)
additions: [imitation + DAgger, goal-bearing network, near-goal detector, fine-tuning on hard episodes with a failed-STOP cost]
vars: {variant: rl_baseline, augment: false, nodes: 4, gpus: 8}
seeds: [0, 1, 2]
stages:
  stage1:
    kind: fit
    defaults: [configs/reachability.yaml, configs/trainer/ddp.yaml]
    overrides: {trainer.num_nodes: "${nodes}", trainer.devices: "${gpus}"}
    seeded: false
  bearing:
    kind: fit
    defaults: [configs/bearing/paper.yaml]
    overrides: {model.bearing.data_root: "${out}/expert_data"}
    inputs: {model.bearing.stage1_checkpoint: stage1.best}
    seeded: false
  near_goal:
    kind: fit
    defaults: [configs/near_goal/cpu.yaml, configs/near_goal/paper.yaml]
    overrides: {model.near_goal.data_root: "${out}/near_goal_data"}
    inputs: {model.near_goal.stage1_checkpoint: stage1.best}
    seeded: false
  imitation:
    kind: fit
    defaults: [configs/il/paper.yaml, "configs/ppo/variants/${variant}.yaml", configs/il/near_goal_input_cpu.yaml,
               configs/trainer/ddp.yaml]
    overrides: {model.model.augment: "${augment}", model.model.goal_fusion: true,
                model.imitation.data_root: "${out}/expert_data",
                trainer.num_nodes: "${nodes}", trainer.devices: "${gpus}"}
    inputs:
      model.model.reachability_checkpoint: stage1.best
      model.model.bearing_checkpoint: bearing.best
      model.model.near_goal_checkpoint: near_goal.best
  finetune:
    kind: fit
    defaults: [configs/ppo/paper.yaml, "configs/ppo/variants/${variant}.yaml", configs/il/finetune_paper.yaml,
               configs/il/finetune_hard_cpu.yaml, configs/il/near_goal_input_cpu.yaml, configs/trainer/ddp.yaml]
    overrides: {model.model.augment: "${augment}", model.model.goal_fusion: true,
                trainer.num_nodes: "${nodes}", trainer.devices: "${gpus}"}
    inputs:
      model.init_checkpoint: imitation.last
      model.model.reachability_checkpoint: stage1.best
      model.model.bearing_checkpoint: bearing.best
      model.model.near_goal_checkpoint: near_goal.best
  test:
    kind: test
    of: finetune
    protocol: test400
    options: {device: cuda}  # one process per shard, the policy on a GPU
  baselines:
    kind: baselines
    protocol: test400
    methods: [random, forward, oracle, sptm, bearing]
    options: {size: 128}
    inputs: {reachability-checkpoint: stage1.best, bearing-checkpoint: bearing.best}
  blind:
    kind: blind
    protocol: test400
report:
  table: {"${variant}": test.episodes, random: baselines.random, forward: baselines.forward,
          oracle: baselines.oracle, sptm: baselines.sptm, bearing walker: baselines.bearing}
