"""TOHO Studio's headless core: bodies, geometry, data, the four TOHO stages, metrics and exporters.

Never imports Qt or pyvista; the desktop app in ``app/`` is a view over this package.
"""

__version__ = "0.1.0"
