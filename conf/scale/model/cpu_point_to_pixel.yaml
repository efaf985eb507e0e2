# @package _global_
# scale=cpu with model=point_to_pixel: narrower point encoder (any of the four: these keys are common to them).
model:
  point_encoder:
    embedding_channels: 256   # global vector 2 x 256 = 512 (= the tile's SAFA vector, as model=add needs)
    per_point_channels: 64
    per_point_hidden: 128
