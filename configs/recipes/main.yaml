# The main job (`python -m memnav.lit fit` with no arguments, `make fit`) at CPU scale: stage 1
# (the CPU default cut to 2 epochs) -> behaviour cloning of the shortest-path expert with one
# DAgger round into the episodic-memory policy reading stage 1's frozen network -> PPO
# fine-tuning with a critic warm-up -> the held-out check against the best blind walker
# (configs/eval/heldout48.yaml). The embedded defaults are memnav/lit/default*.yaml.
description: the main job (CPU; imitation + DAgger, PPO fine-tuning, held-out check)
additions: [imitation + DAgger]
seeds: [0]
stages:
  stage1:
    kind: fit
    defaults: [memnav/lit/default.yaml]
    overrides: {trainer.max_epochs: 2}
    seeded: false
  imitation:
    kind: fit
    defaults: [memnav/lit/default_il.yaml]
    overrides: {model.imitation.data_root: "${out}/expert_data"}
    inputs:
      model.model.reachability_checkpoint: stage1.best
      model.model.encoder_checkpoint: stage1.best
  finetune:
    kind: fit
    defaults: [memnav/lit/default_ppo.yaml]
    inputs:
      model.init_checkpoint: imitation.last
      model.model.reachability_checkpoint: stage1.best
      model.model.encoder_checkpoint: stage1.best
  check:
    kind: check
    of: finetune
    protocol: heldout48
