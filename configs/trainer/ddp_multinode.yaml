# DDP over several machines (e.g. SLURM: `srun python -m memnav.lit fit --config ... --config
# configs/trainer/ddp_multinode.yaml --trainer.num_nodes 4`). Lightning reads the cluster
# environment (SLURM, torchrun's MASTER_ADDR / NODE_RANK) to connect the nodes.
trainer:
  accelerator: gpu
  devices: -1
  strategy: ddp
  sync_batchnorm: true
  num_nodes: 2
