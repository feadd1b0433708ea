# All GPUs of one machine with DDP; combine with any model config:
#   python -m memnav.lit fit --config configs/reachability.yaml --config configs/trainer/ddp.yaml
trainer:
  accelerator: gpu
  devices: -1
  strategy: ddp
  sync_batchnorm: true
  num_nodes: 1
