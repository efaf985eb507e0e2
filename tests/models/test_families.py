"""The model families composed from conf/model: every variant's outputs, gradients, and the refused keys and values."""

from __future__ import annotations

import pytest
import torch
from hydra.errors import ConfigCompositionException, InstantiationException
from hydra.utils import instantiate

from geoloc.errors import InputError
from geoloc.models import GeolocModel, build_model
from geoloc.models.backbones import ResNetBackbone, feature_size
from geoloc.models.families import GlobalFusionModel, PixelToPointModel, PointToPixelModel, TwoDModel

from .conftest import REPO_ROOT, SMALL, SMALL_POINTS

TWO_D = ["es", "es_pol", "safa", "safa_pol"]


def small_model(cfg_factory, *overrides: str, points: bool = True) -> GeolocModel:
    cfg = cfg_factory("summary", [*overrides, *SMALL, *(SMALL_POINTS if points else [])])
    return build_model(cfg.model)


def embed(model: GeolocModel, batch: dict, labels: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
    pano = model.embed_panorama(batch["panorama"])
    if not model.uses_points:
        return pano, model.embed_map(batch["tile"])
    return pano, model.embed_map(batch["tile"], batch["points"], batch["labels"] if labels else None, batch["xyz"])


def assert_embeddings(model, pano, tile, dim=32):
    assert isinstance(model, GeolocModel) and model.embedding_dim == dim
    for out in (pano, tile):
        assert out.shape == (2, dim)
        assert torch.allclose(out.norm(dim=1), torch.ones(2), atol=1e-5)


@pytest.mark.parametrize("name", TWO_D)
def test_two_d_models_embed_both_branches(cfg_factory, small_batch, name):
    model = small_model(cfg_factory, f"model={name}", points=False).eval()
    assert not model.uses_points
    with torch.no_grad():
        assert_embeddings(model, *embed(model, small_batch))
    assert model.branch_parameters()["point"] == model.branch_parameters()["fusion"] == 0


PT_SMALL = "model.point_encoder.d_model=16"


@pytest.mark.parametrize(
    ("name", "encoder", "extra"),
    [
        ("concat", "pointnet", []),
        ("concat", "pointnet2", ["model.semantic_labels=true"]),
        ("concat", "dgcnn", []),
        ("concat", "point_transformer", [PT_SMALL, "model.semantic_labels=true"]),
        ("add", "pointnet", ["model.safa_heads=2", "model.semantic_labels=true"]),
        ("add", "pointnet2", ["model.safa_heads=2"]),
        ("add", "dgcnn", ["model.safa_heads=2"]),
        ("add", "point_transformer", ["model.safa_heads=2", PT_SMALL]),
        ("point_to_pixel", "pointnet", []),
        ("point_to_pixel", "dgcnn", ["model.upsample=false", "model.semantic_labels=true"]),
        ("pixel_to_point", "pointnet", ["model.upsample=false"]),
        ("pixel_to_point", "dgcnn", ["model.semantic_labels=true"]),
    ],
)
def test_multimodal_models_embed_both_branches(cfg_factory, small_batch, name, encoder, extra):
    model = small_model(cfg_factory, f"model={name}", f"model/point_encoder={encoder}", *extra).eval()
    assert model.uses_points
    with torch.no_grad():
        assert_embeddings(model, *embed(model, small_batch, labels="model.semantic_labels=true" in extra))


@pytest.mark.parametrize("name", ["concat", "add", "point_to_pixel", "pixel_to_point"])
@pytest.mark.parametrize("encoder", ["pointnet", "pointnet2", "dgcnn", "point_transformer"])
def test_every_sensible_combination_builds_and_no_other(cfg_factory, name, encoder):
    labels = encoder in ("pointnet", "point_transformer")  # both label settings across the encoders
    overrides = [f"model={name}", f"model/point_encoder={encoder}", f"model.semantic_labels={str(labels).lower()}"]
    point_level = name in ("point_to_pixel", "pixel_to_point")
    if point_level:
        overrides.append("model.upsample=false")
    cfg = cfg_factory("summary", overrides)
    with torch.device("meta"):
        if point_level and encoder in ("pointnet2", "point_transformer"):
            with pytest.raises(InputError, match="downsamples"):
                build_model(cfg.model)
            return
        model = build_model(cfg.model)
    assert model.point.name == encoder and (model.point.label_code is not None) == labels
    assert (model.point.head is not None) == point_level  # the per-point form only for point-level fusion


def test_gradients_reach_every_branch(cfg_factory, small_batch):
    model = small_model(cfg_factory, "model=pixel_to_point", "model.semantic_labels=true").train()
    pano, tile = embed(model, small_batch, labels=True)
    (pano @ tile.T).diagonal().sum().backward()
    for branch in ("panorama", "tile", "point", "fusion"):
        grads = [p.grad for p in getattr(model, branch).parameters()]
        assert all(g is not None and torch.isfinite(g).all() for g in grads), branch
        assert sum(float(g.abs().sum()) for g in grads) > 0, branch
    assert model.point.label_code.proj.weight.grad.abs().sum() > 0


def test_point_to_pixel_gradients_reach_the_points(cfg_factory, small_batch):
    model = small_model(cfg_factory, "model=point_to_pixel", "model/point_encoder=pointnet").train()
    pano, tile = embed(model, small_batch)
    (pano * tile).sum().backward()
    for branch in ("panorama", "tile", "point", "fusion"):
        assert all(p.grad is not None for p in getattr(model, branch).parameters()), branch


def test_feature_map_sizes_follow_the_input_size():
    assert [feature_size(n) for n in (448, 224, 112, 64)] == [14, 7, 4, 2]
    backbone = ResNetBackbone("resnet18", 8).eval()
    with torch.no_grad():
        out = backbone(torch.zeros(1, 3, 112, 224))
    assert out.shape == (1, 8, 4, 7) and backbone.output_size((112, 224)) == (4, 7)


def test_cpu_size_variant_is_config_only(cfg_factory):
    cfg = cfg_factory("summary", ["model=safa_pol", "model.panorama_backbone.arch=resnet34", "model.width=64",
                                  "model.embedding_dim=100", "model.panorama_size=[112,224]", "model.tile_size=112"])
    with torch.device("meta"):
        model = build_model(cfg.model)
    # 112 x 224 -> 4 x 7 positions; the polar strip of a 112 tile is 112 x 224 -> 4 x 7 as well
    assert model.panorama.aggregator.positions == 28 and model.tile.aggregator.positions == 28
    assert model.panorama.projection.out_features == 100  # 64 x 8 = 512 != 100: a Linear follows SAFA


def test_plain_instantiate_returns_the_model(cfg_factory):
    cfg = cfg_factory("summary", ["model=safa", *SMALL])
    with torch.device("meta"):
        assert isinstance(instantiate(cfg.model), GeolocModel)


def test_wrong_input_sizes_name_the_config_key(cfg_factory, small_batch):
    model = small_model(cfg_factory, "model=safa", points=False).eval()
    with pytest.raises(InputError, match="model.panorama_size"):
        model.embed_panorama(torch.zeros(1, 3, 32, 64))
    with pytest.raises(InputError, match="model.tile_size"):
        model.embed_map(torch.zeros(1, 3, 32, 32))


def test_point_models_require_points_and_xyz(cfg_factory, small_batch):
    model = small_model(cfg_factory, "model=pixel_to_point", "model/point_encoder=pointnet").eval()
    with pytest.raises(InputError, match="'points'"):
        model.embed_map(small_batch["tile"])
    with pytest.raises(InputError, match="'xyz'"):
        model.embed_map(small_batch["tile"], small_batch["points"])


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["model=pixel_to_point", "model/point_encoder=pointnet2"], "model/point_encoder=pointnet2 downsamples"),
        (["model=point_to_pixel", "model/point_encoder=point_transformer"], "point_transformer downsamples"),
        (["model=add", "model.point_encoder.embedding_channels=1024"], "model.safa_heads"),
        (["model=safa", "model.panorama_backbone.arch=resnet101"], "model.panorama_backbone.arch"),
        (["model=safa", "+model.es_hidden={panorama:8,tile:8}"], "model.es_hidden sizes the flatten"),
        (["model=es", "+model.safa_heads=4"], "model.safa_heads belongs to aggregation=safa"),
        (["model=safa", "+model.polar_size=[8,16]"], "model.polar_size needs model.polar=true"),
        (["model=concat", "model.operator=multiply"], "model.operator must be one of concat, add"),
    ],
)
def test_meaningless_values_fail_with_the_keys(cfg_factory, overrides, message):
    cfg = cfg_factory("summary", overrides)
    with torch.device("meta"), pytest.raises(InputError, match=message):
        build_model(cfg.model)
    with torch.device("meta"), pytest.raises(InstantiationException, match=message):
        instantiate(cfg.model)  # the same error through Hydra, wrapped


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["model=es", "+model/point_encoder=dgcnn"],
         r"^model=es \(TwoDModel\) takes no key model.point_encoder; GlobalFusionModel, PointToPixelModel and "
         r"PixelToPointModel take it$"),
        (["model=concat", "+model.upsample=true"],
         r"^model=concat \(GlobalFusionModel\) takes no key model.upsample; PointToPixelModel and PixelToPointModel "
         r"take it$"),
        (["model=safa", "+model.semantic_labels=true"], r"model=safa \(TwoDModel\) takes no key model.semantic_labels"),
        (["model=pixel_to_point", "+model.polar=true"],
         r"model=pixel_to_point \(PixelToPointModel\) takes no key model.polar; TwoDModel takes it$"),
        (["model=safa_pol", "+model.upsampel=true"], r"takes no key model.upsampel; its keys: .*aggregation"),
        (["model=pixel_to_point", "+model.point_encoder.kk=4"],
         r"^model=pixel_to_point: model.point_encoder \(DGCNN\) takes no key kk; "
         r"its keys: k, edge_widths, embedding_channels"),
        (["model=pixel_to_point", "~model/point_encoder"],
         r"^model=pixel_to_point \(PixelToPointModel\) needs model.point_encoder \(choose one"),
        (["model=safa_pol", "model.width=abc"], r"^model=safa_pol: model.width='abc' must be int or null$"),
        (["model=es", "model.tile_size=null"], r"^model=es: model.tile_size=null must be int$"),
        (["model=safa", "model.polar=1"], r"^model=safa: model.polar=1 must be bool$"),
        (["model=pixel_to_point", "model.point_encoder.k=2.5"],
         r"^model=pixel_to_point: model.point_encoder.k=2.5 must be int$"),
    ],
)
def test_keys_a_family_does_not_take_or_of_a_wrong_type_fail_in_one_line(cfg_factory, overrides, message):
    cfg = cfg_factory("summary", overrides)
    with torch.device("meta"), pytest.raises(InputError, match=message):
        build_model(cfg.model)


@pytest.mark.parametrize(
    ("name", "family"),
    [("es", TwoDModel), ("es_pol", TwoDModel), ("safa", TwoDModel), ("safa_pol", TwoDModel),
     ("concat", GlobalFusionModel), ("add", GlobalFusionModel), ("point_to_pixel", PointToPixelModel),
     ("pixel_to_point", PixelToPointModel)],
)
def test_each_config_builds_its_family(cfg_factory, name, family):
    cfg = cfg_factory("summary", [f"model={name}"])
    with torch.device("meta"):
        model = build_model(cfg.model)
    assert type(model) is family and model.name == name
    assert family.uses_points == (name not in ("es", "es_pol", "safa", "safa_pol"))


def test_the_shared_base_is_not_a_model_choice(cfg_factory):
    assert sorted(p.stem for p in (REPO_ROOT / "conf" / "model").glob("*.yaml")) == [
        "add", "concat", "es", "es_pol", "pixel_to_point", "point_to_pixel", "safa", "safa_pol"]
    with pytest.raises(ConfigCompositionException):
        cfg_factory("summary", ["model=_base"])


@pytest.mark.parametrize("override", ["model.upsample=true", "model.semantic_labels=true", "model/point_encoder=dgcnn"])
def test_keys_a_two_d_model_lacks_fail_at_composition(cfg_factory, override):
    with pytest.raises(ConfigCompositionException, match=override.split("=")[0].split(".")[-1]):
        cfg_factory("summary", ["model=es", override])


SHARED = ("embedding_dim", "width", "panorama_size", "tile_size", "panorama_backbone", "tile_backbone")
# The keys each variant's config held before the families (one geoloc.models.geoloc_model.GeolocModel class).
SINGLE_CLASS = {
    "es": {"safa_heads": 8, "point_encoder": None, "name": "es", "fusion": None, "aggregation": "flatten_fc",
           "polar": False, "es_hidden": {"panorama": 1024, "tile": 512}},
    "concat": {"safa_heads": 8, "name": "concat", "fusion": "concat", "semantic_labels": True},
    "pixel_to_point": {"safa_heads": 8, "name": "pixel_to_point", "fusion": "pixel_to_point", "upsample": True,
                       "semantic_labels": False, "tile_extent_m": None},
}


@pytest.mark.parametrize("name", list(SINGLE_CLASS))
def test_configs_saved_before_the_families_build_the_same_model(cfg_factory, name):
    """Checkpoints keep their model config: one saved by the single class loads into its family, same weights."""
    from omegaconf import OmegaConf

    extra = {"es": [], "concat": ["model.semantic_labels=true", *SMALL_POINTS], "pixel_to_point": SMALL_POINTS}[name]
    cfg = OmegaConf.to_container(cfg_factory("summary", [f"model={name}", *SMALL, *extra]).model, resolve=True)
    old = {"_target_": "geoloc.models.geoloc_model.GeolocModel", **{k: cfg[k] for k in SHARED}, **SINGLE_CLASS[name]}
    if "point_encoder" in cfg:
        old["point_encoder"] = cfg["point_encoder"]
    device = "cpu" if name == "pixel_to_point" else "meta"  # one real build compares the weights themselves
    with torch.device(device):
        torch.manual_seed(0)
        new_model = build_model(cfg)
        torch.manual_seed(0)
        old_model = build_model(old)
    assert type(old_model) is type(new_model)
    new_state, old_state = new_model.state_dict(), old_model.state_dict()
    assert list(old_state) == list(new_state)
    assert [v.shape for v in old_state.values()] == [v.shape for v in new_state.values()]
    if device == "cpu":
        assert all(torch.equal(old_state[k], new_state[k]) for k in new_state)
