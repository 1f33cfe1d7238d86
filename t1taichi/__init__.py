"""t1taichi: the vertex model with active junctions on Taichi.

Public API only; nothing here initialises Taichi.
"""

from t1taichi.config import ConfigError, JunctionParams, ModelParams, Protocol, RunOptions

__version__ = "0.1.0"

__all__ = ["ConfigError", "JunctionParams", "ModelParams", "Protocol", "RunOptions",
           "__version__"]
