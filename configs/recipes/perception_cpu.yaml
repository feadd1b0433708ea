# The goal-perception stage alone after stage 1 (not in the paper): what it scores on val
# houses (val_bearing_deg, val_near_auc against the bearing network's 29.9 degrees and the
# near-goal detector's 0.938) and what it costs, collection included. Its stage 1 is the one of
# the CPU rows and of `main`.
description: stage 1 -> goal perception (CPU; bearing, distance and near-goal from one network)
additions: [goal-perception network]
vars: {episodes: 400}  # round-0 expert episodes it trains on (the imitation stage collects the rest)
seeds: [0]
stages:
  stage1:
    kind: fit
    defaults: [configs/reachability_cpu.yaml]
    overrides: {trainer.max_epochs: 2}
    seeded: false
  perception:
    kind: fit
    defaults: [configs/perception/cpu.yaml]
    overrides: {model.perception.episodes: "${episodes}", model.perception.data_root: "${out}/expert_data",
                model.perception.near_data_root: "${out}/near_goal_data"}
    inputs: {model.perception.stage1_checkpoint: stage1.best}
    seeded: false
