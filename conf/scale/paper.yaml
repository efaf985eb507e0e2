# @package _global_
# The paper's sizes (FACTS.md "Training"): ResNet50 panorama 448 x 224, ResNet18 tile 224, 4096-D,
# 1024 points, batch 32 per GPU, 60 epochs, ASAM (the default optimizer) with lr 1e-4 x the number
# of GPUs; DDP over every GPU present (Lightning's auto strategy; trainer=ddp for several nodes).
model:
  # The paper's initialisation ("Setting"): the panorama encoder from the Places365 ResNet50 (CSAILVision's
  # file, under its published name in paths.pretrained_dir), the tile encoder from torchvision's ImageNet
  # weights (torch hub cache). A missing file is an error saying where to put it; =null trains from scratch.
  panorama_backbone:
    arch: resnet50
    pretrained: ${paths.pretrained_dir}/resnet50_places365.pth.tar
  tile_backbone:
    arch: resnet18
    pretrained: imagenet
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
# The point counts of the paper's sampling and points studies (sweeps/sampling.yaml, sweeps/points.yaml: 256 to
# 2048) at this scale, in the same ratio to num_points as the paper's to its 1024: here the paper's own.
point_counts: {'256': 256, '512': 512, '1024': 1024, '2048': 2048}
