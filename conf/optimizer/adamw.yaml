# AdamW, the paper's base optimiser: lr 1e-4, weight decay 0.03.
_target_: torch.optim.AdamW
_partial_: true
lr: 1.0e-4
weight_decay: 0.03
# lr x the number of processes (the published code multiplies it by the number of GPUs).
scale_lr_by_world_size: false
