# @package _global_
# The paper's sizes (FACTS.md "Training"): ResNet50 panorama 448 x 224, ResNet18 tile 224, 4096-D,
# 1024 points, batch 32 per GPU, 60 epochs, ASAM (the default optimizer) with lr 1e-4 x the number
# of GPUs; DDP over every GPU present (Lightning's auto strategy; trainer=ddp for several nodes).
model:
  panorama_backbone:
    arch: resnet50
  tile_backbone:
    arch: resnet18
  width: 512
  embedding_dim: 4096
  panorama_size: [224, 448]
  tile_size: 224
data:
  batch_size: 32
  num_workers: 8
  sampling:
    num_points: 1024
# Devices are the trainer config's: auto = every GPU present, DDP when several (trainer=ddp across nodes).
trainer:
  max_epochs: 60
optimizer:
  scale_lr_by_world_size: true
