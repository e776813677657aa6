"""Widgets of the studio (views over ``app.model``); all 3D drawing lives in ``render.py``."""
