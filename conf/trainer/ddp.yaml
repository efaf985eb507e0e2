# DDP over every GPU of the node (and num_nodes nodes: one process per GPU, e.g. under SLURM).
defaults:
  - default
accelerator: gpu
devices: auto
strategy: ddp
sync_batchnorm: false   # the published code keeps per-GPU batch statistics
