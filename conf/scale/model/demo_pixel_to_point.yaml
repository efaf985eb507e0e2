# @package _global_
# scale=demo with model=pixel_to_point: a narrow DGCNN on a 4-NN graph (its edge tensors dominate a CPU step).
model:
  point_encoder:
    k: 4
    embedding_channels: 256
    per_point_channels: 64
    per_point_hidden: 128
