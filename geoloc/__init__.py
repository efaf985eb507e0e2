"""geoloc: image geolocalisation by ground-to-2.5D map matching (PyTorch Lightning + Hydra)."""

__version__ = "0.1.0"
