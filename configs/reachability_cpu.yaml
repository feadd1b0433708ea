# The embedded default of `python -m memnav.lit fit` (memnav/lit/default.yaml), as a file to edit.
# Embedded default of `python -m memnav.lit fit`: stage 1 sized for a 2-core CPU (< 10 min).
# Deviations from the paper for this budget: a small CNN on 64^2 views, Adam (lr 1e-3) instead
# of SGD, and symmetric comparator features; see configs/reachability.yaml for paper scale.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: 4
  log_every_n_steps: 10
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: reachability_cpu}
model:
  class_path: memnav.lit.reachability.ReachabilityModule
  init_args:
    backbone: small
    norm: batch
    views: 4
    hidden: 512
    lr: 0.001
    momentum: 0.9
    weight_decay: 1.0e-07
    augment: true
    threshold: 0.5
    optimizer: adam
    pair_features: symmetric
data:
  class_path: memnav.lit.reach_data.ReachabilityData
  init_args:
    train_scenes: 6
    val_scenes: 2
    test_scenes: 2
    steps: 600
    k: 10
    negative_gap: 50
    pairs: 600
    views: 4
    size: 64
    batch_size: 64
    num_workers: 0
pictures:
  n_points: 2000
  references: 10
checkpoint:
  monitor: val_acc
  mode: max
  save_last: true
  filename: best-{epoch}-{val_acc:.3f}
