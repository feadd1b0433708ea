# Stage 1 at paper scale (§IV-C.1, appendix A): ResNet18, 4 x 128^2 views, 72 train houses,
# random walks of 5000 steps (1 m / 30 deg), k = 10, 1000 positive + 1000 negative pairs per
# house, SGD lr 0.01 momentum 0.9 weight decay 1e-7, batch 256, 30 epochs.
# One GPU:  python -m memnav.lit fit --config configs/reachability.yaml
# Many:     python -m memnav.lit fit --config configs/reachability.yaml --config configs/trainer/ddp.yaml
seed_everything: 0
trainer:
  accelerator: auto
  devices: 1
  max_epochs: 30
  precision: 32-true
  log_every_n_steps: 50
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs, name: reachability}
model:
  class_path: memnav.lit.reachability.ReachabilityModule
  init_args:
    backbone: resnet18
    norm: batch
    views: 4
    hidden: 512
    lr: 0.01
    momentum: 0.9
    weight_decay: 1.0e-07
    augment: true
    threshold: 0.5
data:
  class_path: memnav.lit.reach_data.ReachabilityData
  init_args:
    train_scenes: 72
    val_scenes: 14
    test_scenes: 14
    steps: 5000
    k: 10
    negative_gap: 50
    pairs: 1000
    views: 4
    size: 128
    forward_step: 1.0
    turn_angle: 30.0
    batch_size: 256
    num_workers: 8
pictures:
  n_points: 2000
  references: 10
checkpoint:
  monitor: val_acc
  mode: max
  save_last: true
  filename: best-{epoch}-{val_acc:.3f}
