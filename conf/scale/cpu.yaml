# @package _global_
# Sizes for a CPU (a 2-core laptop): ResNet18 on both branches at 64 channels, a 224 x 112 panorama,
# a 112 tile, 256 points, 512-D embeddings (SAFA's 64 x 8, so no projection), batch 16, 5 epochs.
# Point-encoder widths for the fused models are in scale/model/cpu_<model>.yaml.
model:
  panorama_backbone:
    arch: resnet18
  tile_backbone:
    arch: resnet18
  width: 64
  embedding_dim: 512
  panorama_size: [112, 224]
  tile_size: 112
data:
  batch_size: 16
  eval_batch_size: 32
  num_workers: 2
  sampling:
    num_points: 256
# Devices stay the trainer config's (auto: the CPU here; trainer=ddp_cpu for two processes).
trainer:
  max_epochs: 5
optimizer:
  scale_lr_by_world_size: false
# The point counts of the paper's sampling and points studies (sweeps/sampling.yaml, sweeps/points.yaml: 256 to
# 2048) at this scale: in the paper's ratio to its 1024, i.e. num_points (256) for its 1024.
point_counts: {'256': 64, '512': 128, '1024': 256, '2048': 512}
