"""TOHO Studio, the desktop editor (PySide6 + pyvista) over the headless core ``toho_core``."""
