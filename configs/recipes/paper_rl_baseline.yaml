# The paper's "RL baseline" by the paper's own method at paper scale: stage 1 (ResNet18,
# 4 x 128^2, 72 train houses) -> PPO from scratch (500M env steps, DD-PPO over DDP) -> the 400
# test episodes, with the baselines. Size the cluster with --var nodes=N --var gpus=G;
# `run --backend slurm` submits each stage as a job after the stages it reads.
description: "RL baseline by the paper's method (paper scale; DD-PPO from scratch)"
additions: []
vars: {variant: rl_baseline, nodes: 4, gpus: 8}
seeds: [0, 1, 2]
stages:
  stage1:
    kind: fit
    defaults: [configs/reachability.yaml, configs/trainer/ddp.yaml]
    overrides: {trainer.num_nodes: "${nodes}", trainer.devices: "${gpus}"}
    seeded: false
  ppo:
    kind: fit
    defaults: [configs/ppo/paper.yaml, "configs/ppo/variants/${variant}.yaml", configs/trainer/ddp.yaml]
    overrides: {trainer.num_nodes: "${nodes}", trainer.devices: "${gpus}"}
    inputs: {model.model.reachability_checkpoint: stage1.best}
  test:
    kind: test
    of: ppo
    protocol: test400
    options: {device: cuda}  # one process per shard, the policy on a GPU
  baselines:
    kind: baselines
    protocol: test400
    methods: [random, forward, oracle, sptm]
    options: {size: 128}
    inputs: {reachability-checkpoint: stage1.best}
  blind:
    kind: blind
    protocol: test400
report:
  table: {"${variant}": test.episodes, random: baselines.random, forward: baselines.forward,
          oracle: baselines.oracle, sptm: baselines.sptm}
