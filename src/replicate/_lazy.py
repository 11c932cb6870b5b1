"""Heavy libraries imported on first use: ``from replicate._lazy import pd`` reads as ``import
pandas as pd`` at a module's top, while checking a run (which imports its experiment's module)
still answers a mistake before pandas has loaded."""

import importlib


class LazyModule:
    """The module ``name``, imported when one of its attributes is first read."""

    def __init__(self, name: str):
        self._name = name

    def __getattr__(self, attr: str):
        return getattr(importlib.import_module(self._name), attr)


pd = LazyModule("pandas")
