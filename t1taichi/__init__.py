"""t1taichi: the vertex model with active junctions on Taichi.

Public API only; nothing here initialises Taichi.
"""

import os as _os

# Taichi prints a banner to stdout when imported, which would corrupt ``--json`` output.
_os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")

from t1taichi.config import ConfigError, JunctionParams, ModelParams, Protocol, RunOptions

__version__ = "0.1.0"

__all__ = ["ConfigError", "JunctionParams", "ModelParams", "Protocol", "RunOptions",
           "Simulation", "SimulationError", "load_scene", "__version__"]

_LAZY = {  # importing these loads Taichi; only do it when asked for
    "Simulation": "t1taichi.simulation",
    "SimulationError": "t1taichi.errors",
    "load_scene": "t1taichi.scenes",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 't1taichi' has no attribute {name!r}")
