"""benchmarks/finetune_comparison.py at tiny sizes: its stages run, its table is geoloc-eval's numbers.

The script's geoloc-train and geoloc-eval commands run through their apps' Hydra entries in this process
(``tests/in_process.AppsHere`` in place of its ``subprocess``: five interpreters fewer, ~11 s CPU each); the
commands are still the script's own, and each app's command line is tested as a subprocess elsewhere
(tests/training/test_ddp.py, tests/evaluation/test_eval_app.py).
"""

from __future__ import annotations

import importlib.util
import json

import pytest

from geoloc.apps.train import train
from tests.conftest import compose_config
from tests.in_process import AppsHere
from tests.training.runs import REPO

# experiment=demo/safa_pol shrunk: ResNet18 cut after layer3 as at the demo scale, 8 channels, 32 x 64 panoramas,
# 32 tiles, 64-D, two batches an epoch
TINY = ["model.width=8", "model.embedding_dim=64", "model.panorama_size=[32,64]", "model.tile_size=32",
        "data.batch_size=4", "data.eval_batch_size=40", "data.num_workers=0", "+trainer.limit_train_batches=2",
        "callbacks.model_summary=null", "callbacks.progress_bar=null", "+trainer.enable_progress_bar=false",
        "extras.print_config=false", "logger=none"]


def load_script():
    spec = importlib.util.spec_from_file_location("finetune_comparison", REPO / "benchmarks" / "finetune_comparison.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_the_comparison_runs_its_three_arms_and_tabulates_geoloc_eval(tiny_generated, tmp_path, monkeypatch):
    cfg = compose_config("train", [f"dataset_dir={tiny_generated}", "experiment=demo/safa_pol", *TINY,
                                   "trainer.max_epochs=1"], output_dir=tmp_path / "source")
    train(cfg)
    source = tmp_path / "source" / "run" / "checkpoints" / "best.ckpt"
    out = tmp_path / "comparison"
    script = load_script()
    apps = AppsHere()
    monkeypatch.setattr(script, "subprocess", apps)
    result = script.main(["--model", "safa_pol", "--source", str(source), "--dataset", str(tiny_generated),
                          "--epochs", "1", "--out", str(out), *[f"--train-override={o}" for o in TINY],
                          "--train-override=scheduler.warmup.epochs=0",  # one epoch: no room for a warm-up epoch
                          "--eval-override=data.num_workers=0"])

    assert [r["name"] for r in result["rows"]] == ["zero-shot", "fine-tuned", "from scratch"]
    assert [r["epochs"] for r in result["rows"]] == [0, 1, 1]
    assert result["rows"][0]["checkpoint"] == str(source)
    assert (out / "finetuned" / "init_from.md").read_text().startswith(f"# init_from: {source}")
    assert not (out / "scratch" / "init_from.md").exists()
    for row, folder in zip(result["rows"], ("eval_zero_shot", "eval_fine_tuned", "eval_from_scratch"), strict=True):
        areas = json.loads((out / folder / "metrics.json").read_text())["areas"]
        assert set(areas) == set(result["areas"]) == {"test_grid", "test_irregular", "test_riverside"}
        mean = sum(a["recall@1"] for a in areas.values()) / len(areas)
        assert row["metrics"]["mean"]["recall@1"] == pytest.approx(mean)
        routes = areas["test_grid"]["route_accuracy"]
        assert row["metrics"]["areas"]["test_grid"]["route@10"] == pytest.approx(routes[9])
    table = (out / "comparison.md").read_text()
    assert table.count("| zero-shot |") == 4 and "| fine-tuned | 1 |" in table and "| from scratch | 1 |" in table
    assert [c[2] for c in apps.commands] == ["geoloc.apps.train"] * 2 + ["geoloc.apps.eval"] * 3
    commands = (out / "commands.sh").read_text()
    assert "geoloc-train experiment=finetune/demo_safa_pol init_from=" in commands
    assert commands.count("geoloc-eval") == 3

    # a second call reuses every stage
    again = script.main(["--model", "safa_pol", "--source", str(source), "--dataset", str(tiny_generated),
                         "--epochs", "1", "--out", str(out)])
    assert again["rows"] == [{**r, "train_seconds": None} for r in result["rows"]]
    assert len(apps.commands) == 5


@pytest.mark.parametrize("model", ["pixel_to_point", "safa_pol"])
def test_the_finetune_experiments_keep_the_demo_models_config(tmp_path, model):
    """So that every key of make demo's checkpoint fits (init_strict would pass), with the fine-tuning deltas."""
    from omegaconf import OmegaConf

    tuned = compose_config("train", [f"experiment=finetune/demo_{model}", "init_from=/x.ckpt"], output_dir=tmp_path)
    demo = compose_config("train", [f"experiment=demo/{model}"], output_dir=tmp_path)
    assert OmegaConf.to_container(tuned.model, resolve=True) == OmegaConf.to_container(demo.model, resolve=True)
    assert tuned.optimizer == demo.optimizer and tuned.data == demo.data
    assert tuned.init_from == "/x.ckpt" and tuned.finetune.lr_scale.panorama == 0.1
    assert tuned.scheduler.warmup.epochs == 1 and tuned.trainer.max_epochs == 4
