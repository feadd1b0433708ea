# PPO fine-tuning of an imitation checkpoint at CPU scale (not in the paper, which trains from
# scratch), with PIRLNav's critic warm-up: only the critic learns for the first updates, then the
# actor's learning rate ramps up. A fragment on the CPU base and the variant, after them (the
# agent's options must match the imitation run's: configs/il/cpu.yaml):
#   python -m memnav.lit fit --config configs/ppo/cpu.yaml --config configs/ppo/variants/ep_memory.yaml \
#     --config configs/il/finetune_cpu.yaml --model.init_checkpoint IL_RUN/checkpoints/last.ckpt \
#     --model.model.reachability_checkpoint STAGE1.ckpt --model.model.encoder_checkpoint STAGE1.ckpt
trainer:
  max_steps: -1
  max_time: "00:00:15:00"
  logger:
    init_args: {name: ppo_finetune_cpu}
model:
  init_args:
    init_checkpoint: null  # the imitation run's checkpoint
    model:  # as configs/il/cpu.yaml
      hidden: 512
      head_hidden: 512
      augment: false
      goal_reachability: true
      view_similarity: true
      freeze_encoder: true
    ppo:
      lr: 1.0e-04
      env_seed: 500000  # episodes the imitation rounds never saw
      critic_warmup_updates: 20
      actor_warmup_updates: 20
      reinit_critic: false
    task:  # the imitation run's houses and episodes
      train_scenes: 24
      episodes_per_scene: 50
      difficulties: [easy, medium]
      max_steps: 150
