"""Interaction data: GRAB-layout reading, the procedural corpus, and per-stage datasets."""
