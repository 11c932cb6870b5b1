"""Hydra's plugin for ``python -m replicate -m``: :mod:`.replicate_sweeper`."""
