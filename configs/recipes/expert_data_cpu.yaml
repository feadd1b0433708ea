# Expert data at scale (issue 46; not in the paper): 10,000 expert episodes of the 240
# training houses over all four difficulties (6 a house visit: 2 easy, 2 medium, 1 hard,
# 1 extra; a 200-step limit the extra episodes fit), stored as lossless PNG
# (frame_storage: png) in 800,000 rows of 12 KiB: the dataset never takes more than 9.9 GB
# (ExpertDataset.disk_bound). Stage 1 is the main job's (configs/recipes/main.yaml); the
# goal-perception network trains on these episodes. The recipes that clone on this data
# extend this one (scale_cpu, data_aug_scale_cpu) and compose configs/il/all_bins_cpu.yaml,
# which reads the same dataset. Where the minutes go and what the data buys:
# docs/log/2026-12-24-expert-data-at-scale.md.
description: expert data at scale (CPU; 10,000 episodes of all four difficulties, goal perception)
additions: [goal-perception network]
seeds: [0]
stages:
  stage1:  # the main job's stage 1 (its cache serves both)
    kind: fit
    defaults: [memnav/lit/default.yaml]
    overrides: {trainer.max_epochs: 2}
    seeded: false
  perception:
    kind: fit
    defaults: [configs/perception/cpu.yaml]
    overrides: {model.perception.episodes: 10000, model.perception.collect_workers: 2,
                model.perception.frame_storage: png, model.perception.max_frames: 800000,
                model.task.episodes_per_scene: 6,
                model.task.difficulties: [easy, medium, hard, extra], model.task.max_steps: 200,
                model.perception.near_train_goals: 2, model.perception.cosine_steps: 5500,
                model.perception.data_root: "${out}/expert_data",
                model.perception.near_data_root: "${out}/near_goal_data",
                trainer.max_time: "00:00:10:00"}
    inputs: {model.perception.stage1_checkpoint: stage1.best}
    seeded: false
