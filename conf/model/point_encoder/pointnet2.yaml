# PointNet++ (single-scale grouping): SA(512, r 0.2, 32) -> SA(128, r 0.4, 64) -> SA(all) -> E.
# 1,335,104 parameters at E = 2048. Downsamples: global fusion only (model=add or concat).
_target_: geoloc.models.point_encoders.pointnet2.PointNet2
_partial_: true   # the model adds semantic_labels and the form
centres: [512, 128]   # FPS centres of the first two levels (capped at the number of points)
radii: [0.2, 0.4]     # ball radii, in the normalised [-1, 1] units of the points
nsamples: [32, 64]
embedding_channels: 2048
per_point_channels: 512
per_point_hidden: 1024
dropout: 0.5
