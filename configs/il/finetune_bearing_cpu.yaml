# PPO fine-tuning of a clone of the bearing recipe (configs/il/bearing_cpu.yaml; not in the
# paper): a fragment after configs/ppo/cpu.yaml, a variant and configs/il/finetune_cpu.yaml.
# The agent's options are the bearing clone's; the PPO options are the ones measured on the
# bearing clone (run ppo_ft_exp17, docs/log/2026-12-17-bearing-clone.md: 30 % -> 57 % val after
# 14 min), i.e. memnav/lit/default_ppo.yaml's, on 240 training houses x 5 episodes.
# The cheaper recipe of 2026-12-17 (3989a8f, docs/log/2026-12-17-bearing-recipe.md) used the
# same: 16.7 % -> 27.1 % on 48 val episodes.
#   python -m memnav.lit fit --config configs/ppo/cpu.yaml --config configs/ppo/variants/rl_baseline.yaml \
#     --config configs/il/finetune_cpu.yaml --config configs/il/finetune_bearing_cpu.yaml \
#     --model.init_checkpoint IL_LAST.ckpt --model.model.bearing_checkpoint BEARING_BEST.ckpt \
#     --model.model.reachability_checkpoint STAGE1.ckpt --model.model.encoder_checkpoint STAGE1.ckpt
trainer:
  max_time: "00:00:14:00"
  logger:
    init_args: {name: ppo_finetune_bearing_cpu}
model:
  init_args:
    model:  # as configs/il/bearing_cpu.yaml
      hidden: 256
      head_hidden: 256
      goal_fusion: true
      bearing_checkpoint: runs/bearing/bearing.pt  # the goal-bearing stage's best checkpoint
    ppo:
      critic_warmup_updates: 6
      actor_warmup_updates: 6
    task:
      train_scenes: 240
      episodes_per_scene: 5
      max_steps: 100
