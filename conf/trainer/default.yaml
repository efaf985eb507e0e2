# Lightning's Trainer; accelerator and devices auto: every GPU present (DDP when several), else the CPU.
_target_: lightning.pytorch.trainer.Trainer
default_root_dir: ${paths.output_dir}
min_epochs: 1
max_epochs: 60
accelerator: auto
devices: auto
strategy: auto
num_nodes: 1
precision: 32-true   # bf16-mixed works with ASAM; 16-mixed is refused with ASAM (GradScaler)
check_val_every_n_epoch: 1
log_every_n_steps: 10
num_sanity_val_steps: 0
deterministic: false
# Keeps geoloc's EpochSampler (a DistributedSampler) for training; evaluation gets Lightning's.
use_distributed_sampler: true
