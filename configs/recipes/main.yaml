# The main job (`python -m memnav.lit fit` with no arguments, `make fit`) at CPU scale: stage 1
# (the CPU rows' stage 1: the CPU default cut to 2 epochs) -> goal perception (bearing,
# distance and near-goal from one network, on 3,000 expert episodes and poses around 2 goals
# of each training house, 3.5 minutes of training) -> behaviour cloning of the shortest-path
# expert on those 3,000 episodes with one DAgger round of 300, into the RL-baseline policy
# reading stage 1's frozen network and the perception network -> 1 minute of PPO fine-tuning
# on easy and medium episodes (the check's bins) -> the held-out check against the best blind
# walker (configs/eval/heldout96.yaml: 96 easy/medium test episodes). Where its minutes go
# and what each stage buys: docs/log/2026-12-24-main-job-3000.md.
description: the main job (CPU; goal perception, imitation + DAgger, PPO fine-tuning, held-out check)
additions: [imitation + DAgger, goal-perception network]
seeds: [0]
stages:
  stage1:
    kind: fit
    defaults: [memnav/lit/default.yaml]
    overrides: {trainer.max_epochs: 2}
    seeded: false
  perception:
    kind: fit
    defaults: [configs/perception/cpu.yaml]
    overrides: {model.perception.episodes: 3000, model.perception.near_train_goals: 2,
                model.perception.collect_workers: 2,
                model.perception.cosine_steps: 3000, model.perception.data_root: "${out}/expert_data",
                model.perception.near_data_root: "${out}/near_goal_data",
                trainer.max_time: "00:00:03:30"}
    inputs: {model.perception.stage1_checkpoint: stage1.best}
    seeded: false
  imitation:
    kind: fit
    defaults: [configs/il/cpu.yaml, configs/ppo/variants/rl_baseline.yaml, configs/il/bearing_cpu.yaml,
               configs/il/near_goal_input_cpu.yaml]
    overrides: {model.imitation.data_root: "${out}/expert_data", model.imitation.episodes: 3000,
                model.imitation.collect_workers: 2,
                model.imitation.dagger_rounds: 1, model.imitation.dagger_episodes: 300}
    inputs:
      model.model.reachability_checkpoint: stage1.best
      model.model.encoder_checkpoint: stage1.best
      model.model.bearing_checkpoint: perception.best
      model.model.near_goal_checkpoint: perception.best
  finetune:
    kind: fit
    defaults: [configs/ppo/cpu.yaml, configs/ppo/variants/rl_baseline.yaml, configs/il/finetune_cpu.yaml,
               configs/il/finetune_bearing_cpu.yaml, configs/il/near_goal_input_cpu.yaml]
    overrides: {trainer.max_steps: -1, trainer.max_time: "00:00:01:00"}
    inputs:
      model.init_checkpoint: imitation.last
      model.model.reachability_checkpoint: stage1.best
      model.model.encoder_checkpoint: stage1.best
      model.model.bearing_checkpoint: perception.best
      model.model.near_goal_checkpoint: perception.best
  check:
    kind: check
    of: finetune
    protocol: heldout96
