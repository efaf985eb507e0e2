# @package _global_
# Shared by every debug config: one process on the CPU, no workers, its own output folder.
task_name: debug
extras:
  ignore_warnings: false
callbacks:
  model_summary:
    max_depth: -1
trainer:
  max_epochs: 1
  accelerator: cpu
  devices: 1
  strategy: auto
  detect_anomaly: true
data:
  num_workers: 0
  persistent_workers: false
  pin_memory: false
