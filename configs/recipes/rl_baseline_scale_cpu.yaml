# The RL baseline row's recipe on the expert data at scale (issue 46, item 2): what
# data_aug_scale_cpu.yaml's stages (the goal-perception network, 1,200 expert episodes of
# all four bins, one DAgger round) do without augmentation, against the rl_baseline_cpu rows
# on the same 400 test episodes. Its clone is scale_cpu's clone1200 configuration.
defaults: [data_aug_scale_cpu]
description: RL baseline, near-goal input, on the expert data at scale (CPU; goal perception, imitation, hard fine-tuning)
vars: {variant: rl_baseline, augment: false}
stages:
  test_nosliding: null
report:
  table: {"${variant}, sliding off": null}
