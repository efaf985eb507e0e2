# Point Transformer: fc 3-32-32, block(32), 3 x [TransitionDown to N/4, block] at 64, 128, 256 channels,
# Conv1d 256 -> E. 7,462,464 parameters at E = 2048. Downsamples (N/64 points): global fusion only.
_target_: geoloc.models.point_encoders.point_transformer.PointTransformer
_partial_: true   # the model adds semantic_labels and the form
k: 16          # neighbours of the attention and of the transition-down grouping
d_model: 512   # width inside the attention blocks
stages: 3
embedding_channels: 2048
per_point_channels: 512
per_point_hidden: 1024
dropout: 0.5
