# Two CPU processes (gloo, spawned): DDP on a machine without GPUs, for tests and debugging.
defaults:
  - default
accelerator: cpu
devices: 2
strategy: ddp_spawn
