"""Entry points: one Hydra app per console script, each a thin layer over the stage it runs."""

import geoloc.apps.runtime  # noqa: F401  (registers the resolver of geoloc-train's run folder, which reads a dataset)
