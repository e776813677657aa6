"""Motion: timing curves, the closed-form object motion, Interaction and its baked Take."""
