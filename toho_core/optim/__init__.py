"""Optimisation stages: the post-optimisation of grasp keyframes (``toho_core.optim.grasp``)."""
