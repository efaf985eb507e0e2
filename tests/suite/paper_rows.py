"""What each paper experiment file must set: the known answers of the experiment and sweep tests."""

from __future__ import annotations

# What each row of the paper is, as (model.name, point encoder class or None, upsample) -- the known answers.
P2P_STAR = ("pixel_to_point", "DGCNN", True)
MODELS = {
    "fusion/concat": ("concat", "DGCNN", None), "fusion/add": ("add", "DGCNN", None),
    "fusion/point_to_pixel": ("point_to_pixel", "DGCNN", False),
    "fusion/pixel_to_point": ("pixel_to_point", "DGCNN", False),
    "fusion/point_to_pixel_upsampled": ("point_to_pixel", "DGCNN", True), "fusion/pixel_to_point_upsampled": P2P_STAR,
    "encoders/pointnet": ("add", "PointNet", None), "encoders/pointnet2": ("add", "PointNet2", None),
    "encoders/point_transformer": ("add", "PointTransformer", None), "encoders/dgcnn": ("add", "DGCNN", None),
    "encoders/pointnet_pixel_to_point": ("pixel_to_point", "PointNet", True), "encoders/dgcnn_pixel_to_point": P2P_STAR,
    "complexity/es": ("es", None, None), "complexity/safa_pol": ("safa_pol", None, None),
    "complexity/concat": ("concat", "DGCNN", None), "complexity/add": ("add", "DGCNN", None),
    "complexity/point_to_pixel": ("point_to_pixel", "DGCNN", True), "complexity/pixel_to_point": P2P_STAR,
    "single_vs_multi/es": ("es", None, None),
    "single_vs_multi/pixel_to_point_pointnet": ("pixel_to_point", "PointNet", True),
    "single_vs_multi/pixel_to_point_dgcnn": P2P_STAR,
    "aggregation_polar/es": ("es", None, None), "aggregation_polar/es_pol": ("es_pol", None, None),
    "aggregation_polar/safa": ("safa", None, None), "aggregation_polar/safa_pol": ("safa_pol", None, None),
    "optimizer/safa_adam": ("safa", None, None), "optimizer/safa_asam": ("safa", None, None),
    "optimizer/safa_pol_adam": ("safa_pol", None, None), "optimizer/safa_pol_asam": ("safa_pol", None, None),
    **{f"sampling/{m}_{n}": P2P_STAR for m in ("fps", "rps") for n in (256, 512, 1024, 2048)},
    **{f"points/points_{n}": P2P_STAR for n in (256, 512, 1024, 2048)},
    **{f"categories/{c}": P2P_STAR for c in ("buildings", "buildings_roads", "buildings_roads_water", "all")},
    "semantic_label/without": P2P_STAR, "semantic_label/with": P2P_STAR,
    "heights/real": P2P_STAR, "heights/flat": P2P_STAR, "heights/safa_pol": ("safa_pol", None, None),
}
# The point counts of the paper's sampling and points rows (its 256 to 2048) at each scale: the paper's own at
# scale=paper, in the same ratio to the scale's num_points elsewhere (conf/scale/<scale>.yaml: point_counts).
POINT_COUNTS = {"paper": {256: 256, 512: 512, 1024: 1024, 2048: 2048}, "cpu": {256: 64, 512: 128, 1024: 256, 2048: 512},
                "demo": {256: 32, 512: 64, 1024: 128, 2048: 256}, "laptop": {256: 32, 512: 64, 1024: 128, 2048: 256}}
# Further deltas of rows at scale=cpu (where the experiment tests compose), as config keys -> values (None: the key
# must be null).
DELTAS = {
    **{f"sampling/{m}_{n}": {"data.sampling.method": method, "data.sampling.num_points": POINT_COUNTS["cpu"][n]}
       for m, method in (("fps", "farthest"), ("rps", "random")) for n in (256, 512, 1024, 2048)},
    **{f"points/points_{n}": {"data.sampling.method": "farthest", "data.sampling.num_points": POINT_COUNTS["cpu"][n]}
       for n in (256, 512, 1024, 2048)},
    "categories/buildings": {"data.categories.keep": [4]},
    "categories/buildings_roads": {"data.categories.keep": [4, 13]},
    "categories/buildings_roads_water": {"data.categories.keep": [4, 13, 19]},
    "categories/all": {"data.categories.keep": None},
    "semantic_label/without": {"model.semantic_labels": False}, "semantic_label/with": {"model.semantic_labels": True},
    "optimizer/safa_adam": {"optimizer._target_": "torch.optim.Adam"},
    "optimizer/safa_pol_adam": {"optimizer._target_": "torch.optim.Adam"},
    "optimizer/safa_asam": {"optimizer._target_": "geoloc.training.optimizers.asam", "optimizer.adaptive": True},
    "optimizer/safa_pol_asam": {"optimizer._target_": "geoloc.training.optimizers.asam", "optimizer.adaptive": True},
    **{f"embedding_dim/dim_{d}": {"evaluation.retrieval_dim": d} for d in (16, 32, 64, 128)},
    "embedding_dim/dim_4096": {"evaluation.retrieval_dim": None},
    "culling/culling_50": {"evaluation.culling": 50.0}, "culling/no_culling": {"evaluation.culling": None},
    "culling/hmm_culling_50": {"evaluation.route.method": "hmm", "evaluation.route.hmm.culling": 50.0},
    "culling/hmm_no_culling": {"evaluation.route.method": "hmm", "evaluation.route.hmm.culling": None},
    "heights/real": {"data.point_heights": True}, "heights/flat": {"data.point_heights": "flat"},
}
