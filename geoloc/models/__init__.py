"""Panorama, tile and point encoders, SAFA, the polar transform and the fusion blocks.

``build_model(cfg.model)`` (or ``hydra.utils.instantiate(cfg.model)``) gives a ``GeolocModel``.
"""

from geoloc.models.geoloc_model import GeolocModel, build_model

__all__ = ["GeolocModel", "build_model"]
