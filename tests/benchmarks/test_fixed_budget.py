"""benchmarks/fixed_budget.py: recipes side by side for the same budget, compared in one JSON and Markdown table."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _module():
    spec = importlib.util.spec_from_file_location("fixed_budget", REPO / "benchmarks" / "fixed_budget.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_recipes_parse_and_compare_against_the_first():
    fb = _module()
    assert fb.parse_recipe("smooth: loss.label_smoothing=0.1 'callbacks=[default,ema]'") == (
        "smooth", ["loss.label_smoothing=0.1", "callbacks=[default,ema]"])
    assert fb.parse_recipe("today:") == ("today", [])
    assert fb.max_time(20) == "00:00:00:20" and fb.max_time(90061) == "01:01:01:01"
    with pytest.raises(fb.InputError, match="plain name"):
        fb.parse_recipe("loss.label_smoothing=0.1")
    results = {
        "today": {"val_top1": 20.0, "mean_top1": 10.0, "mean_route": 50.0,
                  "areas": {"a": {"top1": 8.0, "route": 40.0}, "b": {"top1": 12.0, "route": 60.0}}},
        "new": {"val_top1": 25.0, "mean_top1": 15.0, "mean_route": None,
                "areas": {"a": {"top1": 10.0, "route": 50.0}, "b": {"top1": 20.0, "route": None}}},
    }
    c = fb.compare(results)["new"]
    assert c["val_top1"] == {"diff": 5.0, "ratio": 1.25}
    assert c["areas"]["a"]["top1"] == {"diff": 2.0, "ratio": 1.25} and c["areas"]["b"]["top1"]["diff"] == 8.0
    assert c["areas"]["a"]["route"] == {"diff": 10.0, "ratio": 1.25}
    assert c["areas"]["b"]["route"] == {"diff": None, "ratio": None} and c["mean_route"]["diff"] is None


@pytest.mark.slow
def test_two_recipes_side_by_side_on_a_prepared_city(prepared_dataset, tmp_path):
    fb = _module()
    out = tmp_path / "fb"
    # tiny: SAFA-Pol at the demo scale, 2 training batches an epoch, a 20 s budget, one worker-less process each
    code = fb.main(["--budget-min", str(20 / 60), "--experiment", "demo/safa_pol", "--dataset-dir",
                    str(prepared_dataset), "--out", str(out), "--poll-s", "0.5",
                    "--recipe", "today:", "--recipe", "smooth: loss.label_smoothing=0.1",
                    "--common", "trainer.max_epochs=2", "+trainer.limit_train_batches=2", "data.num_workers=0",
                    "trainer.precision=32-true", "callbacks.progress_bar=null", "callbacks.model_summary=null"])
    report = json.loads((out / "fixed_budget.json").read_text())
    assert code == 0, [(n, (out / n / "console.log").read_text()[-2000:]) for n in ("today", "smooth")]
    assert list(report["results"]) == ["today", "smooth"] and report["recipes"]["smooth"] == [
        "loss.label_smoothing=0.1"]
    assert report["budget"] == {"wall_min": 20 / 60, "threads": 1, "core_min": 20 / 60}
    manifest = json.loads((prepared_dataset / "manifest.json").read_text())
    test_areas = sorted(a["name"] for a in manifest["areas"] if a["split"] == "test")
    for name, r in report["results"].items():
        assert r["returncode"] == 0 and 1 <= r["epochs_done"] <= 2, name
        assert sorted(r["areas"]) == test_areas
        assert all(0 <= m["top1"] <= 100 and m["route"] is not None for m in r["areas"].values())
        assert r["mean_top1"] == pytest.approx(sum(m["top1"] for m in r["areas"].values()) / len(test_areas))
        config = (out / name / ".hydra" / "overrides.yaml").read_text()
        assert "++trainer.max_time=00:00:00:20" in config
    smooth, today = report["results"]["smooth"], report["results"]["today"]
    diff = report["comparison"]["smooth"]["areas"][test_areas[0]]["route"]["diff"]
    assert diff == pytest.approx(smooth["areas"][test_areas[0]]["route"] - today["areas"][test_areas[0]]["route"])
    table = (out / "fixed_budget.md").read_text()
    assert "| smooth | `loss.label_smoothing=0.1` |" in table and "Against `today`" in table


def test_every_recipe_of_the_levers_file_composes(cfg_factory):
    import yaml
    from hydra.utils import instantiate

    recipes = yaml.safe_load((REPO / "benchmarks" / "recipes" / "demo_levers.yaml").read_text())
    assert list(recipes)[0] == "today" and recipes["today"] == []
    for name, overrides in recipes.items():
        cfg = cfg_factory("train", ["experiment=demo/pixel_to_point", *overrides])
        assert cfg.trainer.max_epochs == 7, name  # the demo's schedule, whatever the lever
    cfg = cfg_factory("train", ["experiment=demo/pixel_to_point", *recipes["all"]])
    targets = {c._target_.rsplit(".", 1)[1] for c in cfg.callbacks.values() if c}
    assert {"EMA", "GeographicBatches", "BatchNormSync", "TimeBudgetSchedule"} <= targets
    assert cfg.loss.label_smoothing == 0.1 and cfg.loss.learnable_temperature and cfg.scheduler.warmup.epochs == 1
    assert type(instantiate(cfg.callbacks.ema)).__name__ == "EMA"


def test_every_recipe_gets_the_chosen_precision_before_its_own_overrides(tmp_path):
    fb = _module()
    cmd = fb.train_args("r", ["trainer.precision=bf16-mixed"], ["a=1"], "demo/safa_pol", None, tmp_path, 60, 0,
                        "32-true")
    assert cmd.index("trainer.precision=32-true") < cmd.index("trainer.precision=bf16-mixed")  # the recipe wins
    assert "trainer.precision=32-true" not in fb.train_args("r", [], [], "demo/safa_pol", None, tmp_path, 60, 0)


def test_without_a_dataset_the_default_city_is_prepared_once_before_any_recipe_starts(tmp_path, monkeypatch):
    """Left to each recipe's geoloc-train, two recipes would prepare the same folder at once (they raced)."""
    fb = _module()
    events: list[tuple[str, list[str]]] = []

    class Done:
        returncode = 0

    def fake_run(cmd, **kwargs):
        events.append(("prepare", list(cmd)))
        return Done()

    def fake_popen(cmd, **kwargs):
        events.append(("recipe", list(cmd)))
        raise RuntimeError("stop after the first recipe's start")

    monkeypatch.setattr(fb.subprocess, "run", fake_run)
    monkeypatch.setattr(fb.subprocess, "Popen", fake_popen)
    with pytest.raises(RuntimeError, match="first recipe"):
        fb.main(["--budget-min", "1", "--out", str(tmp_path / "fb"), "--precision", "32-true", "--recipe", "a:",
                 "--recipe", "b: loss.label_smoothing=0.1"])
    assert [kind for kind, _ in events] == ["prepare", "recipe"]
    prepare_dir = next(a for a in events[0][1] if a.startswith("dataset_dir="))
    assert events[0][1][1:3] == ["-m", "geoloc.apps.prepare"] and prepare_dir.endswith("synthetic-seed0'")
    assert prepare_dir in events[1][1]  # the recipe trains on the folder just prepared, not its own
