"""The authors' files that some tests read from ``../shared/data`` (not shipped with t1taichi).

A test that needs one calls :func:`need`, which skips it with a reason that says what is
missing and where it comes from (``pytest -ra``, the default here, lists the reasons).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from t1taichi.mesh import authors_mesh_hint

#: Where the shared data sit: beside the repository, as ``../shared/data``.
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def need(name: str) -> Path:
    """``SHARED_DATA / name``, or skip the calling test saying where that file comes from."""
    path = SHARED_DATA / name
    if not path.exists():
        hint = authors_mesh_hint(path) or "it comes with ../shared"
        pytest.skip(f"needs {path}, which is not here: {hint}")
    return path
