# Stage 2 at CPU scale, the paper's "RL baseline" (no memory, no augmentation); the other
# ablations are one fragment each on top (configs/ppo/variants/):
#   python -m memnav.lit fit --config configs/ppo/cpu.yaml --config configs/ppo/variants/ep_memory.yaml \
#     --model.model.reachability_checkpoint STAGE1.ckpt
# Sized for a 2-core CPU: small CNN, 4 x 64^2, 4 train houses, easy episodes (the paper's
# scale: configs/ppo/paper.yaml). Runs log under runs/ppo_cpu: pass
# --trainer.logger.init_args.name ppo_ep_memory_cpu (say) to keep variants apart. Every option
# is spelled out; see memnav/lit/options.py and
# memnav/models/agent.py for what each does.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_steps: 20000
  log_every_n_steps: 5
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: ppo_cpu}
model:
  class_path: memnav.lit.ppo.PPOModule
  init_args:
    model:
      backbone: small
      size: 64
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
      num_envs: 4
      rollout_steps: 64
      ppo_epochs: 2
      num_minibatches: 2
      lr: 2.5e-04
      gamma: 0.99
      gae_lambda: 0.95
      clip: 0.2
      value_coef: 0.5
      entropy_coef: 0.01
      max_grad_norm: 0.5
      aux_coef: 0.0
      max_env_steps: null
      policy_lag: 1  # the next rollout collected while this one is learnt: 10 % less wall time for
                     # 30,720 fine-tuning env steps and val128 success 11.7 % against 6.2 % at
                     # lag 0 (docs/log/2026-12-24-main-job.md); 0: the sequential sampler
    task:
      train_scenes: 4
      scenes: null
      episodes_per_scene: 100
      difficulties: [easy]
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
      env_groups: 1  # the sequential sampler: measured best on 2 cores (bench train --grid, docs/benchmarks.md)
      torch_threads: null  # torch's default, one per core (2 beat 1 by 1.3x here)
      render_threads: 1  # LP_NUM_THREADS of the workers
    evaluation:  # test/validate: 4 held-out houses x 12 consecutive episodes, 3 per bin
      scenes: 4
      episodes_per_scene: 12
      difficulties: [easy, medium, hard, extra]
      greedy: true
      seed: 0
      max_steps: null
      source: null
      during_fit: false
checkpoint:
  every_n_train_steps: 200
  save_last: true
