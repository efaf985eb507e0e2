"""Panorama, tile and point encoders, SAFA, the polar transform and the fusion blocks."""
