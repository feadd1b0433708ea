# Imitation stage at the paper's scale (not in the paper; VGM's and VLN-CE's recipes): the
# paper's "RL baseline" agent (ResNet18 trained end to end, 4 x 128^2, 72 train houses) cloned
# from the shortest-path expert, about 200 episodes per house as VGM, then three DAgger rounds.
# The other variants are PPO's fragments (configs/ppo/variants/); on GPUs add
# configs/trainer/ddp.yaml (each rank collects its own share of the houses and episodes):
#   python -m memnav.lit fit --config configs/il/paper.yaml --config configs/ppo/variants/ep_memory.yaml \
#     --config configs/trainer/ddp.yaml --model.model.reachability_checkpoint STAGE1.ckpt
# then PPO fine-tuning from its checkpoint: configs/il/finetune_paper.yaml. Dataset: 72 x 200
# episodes x ~30 frames x 192 KiB (4 x 128^2) = ~80 GiB per rank at most (max_frames bounds it;
# the oldest episodes are dropped first).
seed_everything: 0
trainer:
  accelerator: gpu
  devices: 1
  max_epochs: -1  # the module stops after its last round's epochs
  gradient_clip_val: 1.0
  log_every_n_steps: 50
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: il}
model:
  class_path: memnav.lit.imitation.ImitationModule
  init_args:
    model:
      backbone: resnet18
      size: 128
      views: 4
      hidden: 512
      head_hidden: 512
      memory: none
      reachability_checkpoint: null  # a stage-1 checkpoint (the memory variants need one)
      threshold: 0.5
      augment: false
      goal_reachability: false
      view_similarity: false
      encoder_checkpoint: null
      freeze_encoder: false
      stop_bias: 0.0
      aux_head: false
    imitation:
      episodes: 14400
      dagger_rounds: 3
      dagger_episodes: 3600
      beta: 0.75
      learner_greedy: false
      epochs_per_round: 4
      batch_size: 32
      lr: 2.5e-04
      inflection_weight: 3.2
      prev_action_dropout: 0.5
      entropy_floor: 0.0
      entropy_coef: 0.1
      collect_workers: 16
      data_root: runs/expert_data
      max_frames: 450000
      seed: 0
      val_episodes: 200
      aux_coef: 0.0  # > 0 with model.aux_head: regress where the goal lies (not in the paper)
      augment_copies: 0  # fresh augmented draws every batch (the encoder trains here)
    task:
      train_scenes: 72
      episodes_per_scene: 200
      difficulties: [easy, medium, hard]
      max_steps: 500
    workers:
      vector_context: null
      env_step_timeout: 300.0
    evaluation:
      scenes: null
      episodes_per_scene: 20
      difficulties: [easy, medium, hard, extra]
      greedy: true
      seed: 0
checkpoint:
  save_last: true
