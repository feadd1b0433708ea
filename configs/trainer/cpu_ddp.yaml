# Two CPU processes with DDP over gloo: checks multi-process training without a GPU.
trainer:
  accelerator: cpu
  devices: 2
  strategy: ddp
