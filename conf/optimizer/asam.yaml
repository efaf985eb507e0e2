# ASAM (adaptive sharpness-aware minimisation, pytorch-optimizer's SAM with adaptive=true) around
# AdamW: rho 2.5, lr 1e-4, weight decay 0.03 (the paper). Two forward/backward passes per step.
_target_: geoloc.training.optimizers.asam
_partial_: true
lr: 1.0e-4
weight_decay: 0.03
rho: 2.5
adaptive: true
base: adamw
scale_lr_by_world_size: false
