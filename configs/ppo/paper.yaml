# Stage 2 at the paper's scale, the "RL baseline" (no memory, no augmentation); the other
# ablations are one fragment each on top (configs/ppo/variants/). ResNet18, 4 x 128^2, 72
# train houses, 500M env steps; on GPUs add --config configs/trainer/ddp.yaml (runs log under
# runs/ppo: pass --trainer.logger.init_args.name to keep variants apart):
#   python -m memnav.lit fit --config configs/ppo/paper.yaml --config configs/ppo/variants/lt_memory.yaml \
#     --config configs/trainer/ddp.yaml --model.model.reachability_checkpoint STAGE1.ckpt
seed_everything: 0
trainer:
  accelerator: gpu
  devices: 1
  max_steps: 10000000
  log_every_n_steps: 50
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: ppo}
model:
  class_path: memnav.lit.ppo.PPOModule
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
      encoder_checkpoint: null
      freeze_encoder: false
      stop_bias: 0.0
      aux_head: false
    ppo:
      num_envs: 16
      rollout_steps: 64
      ppo_epochs: 2
      num_minibatches: 2
      lr: 9.0e-05
      gamma: 0.99
      gae_lambda: 0.95
      clip: 0.2
      value_coef: 0.5
      entropy_coef: 0.01
      max_grad_norm: 0.5
      aux_coef: 0.0
      max_env_steps: 500000000
    task:
      train_scenes: 72
      scenes: null
      episodes_per_scene: 100
      difficulties: [easy, medium, hard]
      max_steps: 500
      slack_reward: -0.01
      progress_reward: 1.0
      progress_mode: delta
      success_reward: 2.5
      failed_stop_reward: 0.0
    workers:
      vector_context: null
      env_step_timeout: 300.0
      max_env_restarts: 3
      env_groups: 1  # 2 overlaps acting and rendering; `bench gpu` times both on a GPU node
      torch_threads: null  # torch's default
      render_threads: null  # Mesa's default (no effect with EGL on a GPU)
    evaluation:  # test: 100 consecutive episodes per house (the long-term memory persists over them)
      scenes: null
      episodes_per_scene: 100
      difficulties: [easy, medium, hard, extra]
      greedy: true
      seed: 0
      max_steps: null
      source: null
      during_fit: false
checkpoint:
  every_n_train_steps: 2000
  save_last: true
