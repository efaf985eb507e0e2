# @package _global_
# Sizes for `make demo` (geoloc.apps.demo): scale=cpu cut further so that both models train and test inside
# the demo's 20-minute budget on a 2-core CPU (at scale=cpu one epoch of one model alone takes about 25 min
# there). Shared by the 2-D baseline and the 2.5D model wherever they share a branch, so the comparison is
# fair: ResNet18 truncated after layer3 (stages=3, stride 16) on both image branches at width 64, a 48 x 96
# panorama (3 x 6 positions), a 64 tile (4 x 4), 512-D embeddings (SAFA's 64 x 8), batch 32 (in-batch
# negatives), 128 points, 7 epochs, AdamW at lr 2e-3 (one pass a step; the paper's ASAM takes two).
# The settings were chosen by the runs listed in docs/performance.md ("make demo").
# Point-encoder sizes of the 2.5D model are in scale/model/demo_pixel_to_point.yaml.
model:
  panorama_backbone:
    arch: resnet18
    stages: 3
  tile_backbone:
    arch: resnet18
    stages: 3
  width: 64
  embedding_dim: 512
  panorama_size: [48, 96]
  tile_size: 64
data:
  batch_size: 32
  eval_batch_size: 100
  num_workers: 1
  sampling:
    num_points: 128
trainer:
  max_epochs: 7
  precision: auto   # bf16-mixed where the processor runs it fast, else 32-true (geoloc/training/precision.py)
optimizer:
  lr: 2.0e-3
  scale_lr_by_world_size: false
# The point counts of the paper's sampling and points studies (sweeps/sampling.yaml, sweeps/points.yaml: 256 to
# 2048) at this scale: in the paper's ratio to its 1024, i.e. num_points (128) for its 1024. A pixel-to-point*
# step at these sizes costs 4.9 / 7.7 / 17.3 s of CPU with 128 / 256 / 512 points (docs/performance.md): the
# paper's own 2048 takes over 30x a demo row (3 steps did not finish in 10 minutes).
point_counts: {'256': 32, '512': 64, '1024': 128, '2048': 256}
