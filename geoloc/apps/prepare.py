"""``geoloc-prepare``: world -> dataset folder in the published layout.

    geoloc-prepare world=synthetic world.seed=0 world.extent_m=2000 dataset_dir=<folder>
    geoloc-prepare world=osm world.path=<extract.osm|.osm.bz2|.osm.pbf> dataset_dir=<folder>

Resumable: run it again after a kill and it finishes without redoing finished work; a finished
dataset with the same config is recognised and left alone unless ``overwrite=true``.
"""

from __future__ import annotations

from omegaconf import DictConfig

from geoloc.apps.runtime import app_main, task_wrapper


@task_wrapper("geoloc-prepare")
def prepare(cfg: DictConfig) -> str:
    from geoloc.prepare.pipeline import prepare_dataset

    return str(prepare_dataset(cfg).path.parent)


@app_main("prepare", "geoloc-prepare")
def main(cfg: DictConfig) -> str:
    return prepare(cfg)


if __name__ == "__main__":
    main()
