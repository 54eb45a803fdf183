"""Schedulers of the hybrid's blending coefficient lambda."""
