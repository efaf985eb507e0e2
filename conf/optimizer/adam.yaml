# Adam (the paper's "Adam vs ASAM" comparison): lr 1e-4, L2 weight decay 0.03.
_target_: torch.optim.Adam
_partial_: true
lr: 1.0e-4
weight_decay: 0.03
scale_lr_by_world_size: false
