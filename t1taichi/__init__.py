"""t1taichi: the vertex model with active junctions on Taichi.

Public API only; nothing here initialises Taichi.
"""

import os as _os

# Taichi prints a banner to stdout when imported, which would corrupt ``--json`` output.
_os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")

from t1taichi.config import ConfigError, JunctionParams, ModelParams, Protocol, RunOptions

__version__ = "0.1.0"

__all__ = ["ConfigError", "JunctionParams", "ModelParams", "Protocol", "RunOptions",
           "__version__"]
