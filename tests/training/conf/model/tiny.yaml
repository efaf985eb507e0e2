# A stand-in model with the GeolocModel API (tests/training/standins.py), on the test search path.
_target_: tests.training.standins.TinyModel
name: tiny
embedding_dim: 16
uses_points: false
dropout: 0.2
panorama_size: [32, 64]
tile_size: 32
