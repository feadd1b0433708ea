# Imitation stage at CPU scale (not in the paper): behaviour cloning of the shortest-path
# expert + DAgger rounds, for the paper's "RL baseline" agent; the other variants are the
# same fragments as PPO's (configs/ppo/variants/), e.g.
#   python -m memnav.lit fit --config configs/il/cpu.yaml --config configs/ppo/variants/ep_memory.yaml \
#     --model.model.reachability_checkpoint STAGE1.ckpt --model.model.encoder_checkpoint STAGE1.ckpt
# then PPO fine-tuning from its checkpoint: configs/il/finetune_cpu.yaml. The CPU recipe reads
# the frozen stage-1 encoder (its per-view features are computed once and reused by every
# epoch), R(x_t, goal) and the view-goal similarities; the expert's episodes are collected once
# into runs/expert_data/<hash of the settings> and reused by later runs. Every option is spelled
# out; see memnav/lit/imitation.py and memnav/models/agent.py.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: -1  # the module stops after its last round's epochs
  max_time: "00:00:40:00"
  gradient_clip_val: 1.0
  log_every_n_steps: 5
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: il_cpu}
model:
  class_path: memnav.lit.imitation.ImitationModule
  init_args:
    model:
      backbone: small
      size: 64
      views: 4
      hidden: 512
      head_hidden: 512
      memory: none
      reachability_checkpoint: null  # a stage-1 checkpoint (memory, goal_reachability)
      threshold: 0.5
      augment: false
      goal_reachability: true
      view_similarity: true
      encoder_checkpoint: null  # the same stage-1 checkpoint: its g, frozen
      freeze_encoder: true
      stop_bias: 0.0
      aux_head: false
    imitation:
      episodes: 1200
      dagger_rounds: 2
      dagger_episodes: 400
      beta: 0.75
      learner_greedy: false
      epochs_per_round: 8
      batch_size: 32
      lr: 1.0e-03
      inflection_weight: 3.2
      entropy_floor: 0.0
      entropy_coef: 0.1
      collect_workers: 4
      data_root: runs/expert_data
      max_frames: 100000
      seed: 0
      val_episodes: 40
      aux_coef: 0.0  # > 0 with model.aux_head: regress where the goal lies (not in the paper)
      augment_copies: 4  # data_aug with a frozen encoder: 4 augmented draws per frame, encoded
                         # once (not in the paper; fresh draws every batch cost ~8 min an epoch)
    task:
      train_scenes: 24
      episodes_per_scene: 50
      difficulties: [easy, medium]
      max_steps: 150
    workers:
      vector_context: null
      env_step_timeout: 300.0
    evaluation:
      scenes: 4
      episodes_per_scene: 10
      difficulties: [easy, medium]
      greedy: true
      seed: 0
checkpoint:
  save_last: true
