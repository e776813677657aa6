"""Evaluation: paper-style tables per stage (``toho eval <stage>``), one module per stage."""
