# PPO fine-tuning of an imitation checkpoint at the paper's scale (not in the paper), with
# PIRLNav's schedule (critic warm-up, then a linear actor learning-rate ramp). A fragment after
# the paper base and the variant (the agent's options must match configs/il/paper.yaml's run):
#   python -m memnav.lit fit --config configs/ppo/paper.yaml --config configs/ppo/variants/lt_memory.yaml \
#     --config configs/il/finetune_paper.yaml --config configs/trainer/ddp.yaml \
#     --model.init_checkpoint IL_RUN/checkpoints/last.ckpt --model.model.reachability_checkpoint STAGE1.ckpt
trainer:
  logger:
    init_args: {name: ppo_finetune}
model:
  init_args:
    init_checkpoint: null  # the imitation run's checkpoint
    ppo:
      lr: 9.0e-05
      env_seed: 500000  # episodes the imitation rounds never saw
      critic_warmup_updates: 500
      actor_warmup_updates: 500
      reinit_critic: true
