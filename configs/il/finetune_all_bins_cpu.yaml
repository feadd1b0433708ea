# PPO fine-tuning on the all-bins clone's own distribution (not in the paper; issue 46, item 2):
# a fragment after configs/il/finetune_hard_cpu.yaml. The clone of configs/il/all_bins_cpu.yaml
# learnt from easy to extra demonstrations, but finetune_hard_cpu.yaml fine-tunes it on easy to
# hard episodes of at most 250 steps: on val128 that took hard + extra from 11 to 1 success
# (docs/log/2026-12-25-all-bins-clone.md). Here PPO sees all four bins, two episodes of each per
# house, with the test protocol's step limit of 500; the failed-STOP cost stays 0.5.
model:
  init_args:
    task:
      episodes_per_scene: 8
      difficulties: [easy, medium, hard, extra]
      max_steps: 500
