# The main job's clone (3,000 easy and medium expert episodes, one DAgger round; before PPO)
# scored on the 128 val episodes of all four bins: what a clone that never saw a hard or
# extra demonstration does there, beside scale_cpu.yaml's clones (issue 46, item 2).
defaults: [main]
description: the main job's clone on val (CPU; goal perception, imitation + DAgger on easy and medium)
stages:
  finetune: null
  check: null
  val:
    kind: test
    of: imitation
    protocol: val128
    shards: 2
