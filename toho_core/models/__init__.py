"""The networks of the four stages. Import the module you need (``toho_core.models.sampler``, ...);
this package imports nothing eagerly so one network's dependencies never load another's."""
