"""Embedding export, retrieval recall, PCA, route localisation and complexity."""
