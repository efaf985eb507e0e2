"""Entry points: one Hydra app per console script, each a thin layer over the stage it runs."""
