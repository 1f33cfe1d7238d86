"""The reference code's JSON mesh format (ActiveJunctionModel), read and written.

``{"mesh": {"vertices": [{"id", "r": [x, y], "type", "boundary", ...}, ...],
"faces": [{"id", "vertices": [...], "type", "outer", "A0", "P0", ...}, ...], "l0": ...}}``.
Faces list their vertices counter-clockwise; the outer face (``"outer": true``, clockwise) is
skipped and rebuilt from the topology.  Vertex ``type`` "left"/"right" marks the pulled
vertices (−1/+1); "top"/"bottom" (pulled along y by the reference code, with zero force in the
published scripts) are read as not pulled.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from t1taichi.config import CELL_TYPES, CellType
from t1taichi.mesh.tissue import MeshError, Tissue

__all__ = ["read_ajm_json", "write_ajm_json", "AUTHORS_MESHES", "authors_mesh_hint"]

_PULL = {"left": -1, "right": 1}

#: The authors' meshes that scenes and tests read from ``../shared/data``, and where each comes
#: from in their repository.  They are GPL-2.0 and not shipped with t1taichi.
AUTHORS_MESHES = {
    "ajm_honeycomb_14LR.json": "eLife/Figure2/honeycomb_14LR_centered_noconstraint.json",
    "ajm_random_40x40.json": "eLife/Figure6/random_40x40_patch.json",
}
_AUTHORS_REPO = "https://github.com/sknepneklab/ActiveJunctionModel"


def authors_mesh_hint(path) -> str | None:
    """Where to get one of the authors' meshes (:data:`AUTHORS_MESHES`), or ``None``.

    Examples
    --------
    >>> authors_mesh_hint("../shared/data/ajm_random_40x40.json").startswith("it is the")
    True
    """
    source = AUTHORS_MESHES.get(Path(path).name)
    if source is None:
        return None
    return (f"it is the authors' {source} from {_AUTHORS_REPO} (GPL-2.0, not shipped with "
            f"t1taichi): copy it to {path}")


def _require(rec, key, where):
    if key not in rec:
        raise MeshError(f"{where} has no {key!r}")
    return rec[key]


def read_ajm_json(path, return_extras: bool = False, m_init: float = 0.5):
    """Read a mesh in the reference code's JSON format.

    Parameters
    ----------
    path : str or Path
    return_extras : bool
        Also return ``{"A0": (C,), "P0": (C,), "l0": float}`` from the file.
    m_init : float
        Initial myosin on every half-edge.

    Raises
    ------
    MeshError
        Naming the file, the record and the key that is wrong.
    """
    path = Path(path)
    try:
        text = path.read_text()
        data = json.loads(text)
    except FileNotFoundError:
        hint = authors_mesh_hint(path)
        raise MeshError(f"{path}: no such file" + (f"; {hint}" if hint else "")) from None
    except UnicodeDecodeError as err:
        raise MeshError(f"{path}: not valid JSON ({err})") from None
    except json.JSONDecodeError as err:
        if not text.strip():
            raise MeshError(f"{path}: empty file, not a mesh (expected the reference code's "
                            'JSON, {"mesh": {"vertices": [...], "faces": [...]}})') from None
        raise MeshError(f"{path}: not valid JSON ({err})") from None
    mesh = data.get("mesh") if isinstance(data, dict) else None
    if not isinstance(mesh, dict):
        raise MeshError(f"{path}: expected a top-level object with a 'mesh' table")
    verts = _require(mesh, "vertices", f"{path}: mesh")
    faces = _require(mesh, "faces", f"{path}: mesh")
    ids = {}
    x = np.zeros((len(verts), 2))
    pull = np.zeros(len(verts), np.int8)
    for i, v in enumerate(verts):
        where = f"{path}: vertex record {i}"
        vid = _require(v, "id", where)
        r = _require(v, "r", where)
        if not (isinstance(r, list) and len(r) >= 2):
            raise MeshError(f"{where}: 'r' must be [x, y], got {r!r}")
        ids[vid] = i
        x[i] = r[:2]
        pull[i] = _PULL.get(v.get("type", "regular"), 0)
    cells, ctype, A0, P0 = [], [], [], []
    for i, f in enumerate(faces):
        where = f"{path}: face record {i}"
        if f.get("outer", False):
            continue
        vs = _require(f, "vertices", where)
        try:
            cells.append([ids[v] for v in vs])
        except KeyError as err:
            raise MeshError(f"{where}: unknown vertex id {err.args[0]}") from None
        tname = f.get("type", CELL_TYPES[CellType.PASSIVE])
        if tname not in CELL_TYPES:
            raise MeshError(f"{where}: type {tname!r} is not one of {CELL_TYPES}")
        ctype.append(CELL_TYPES.index(tname))
        A0.append(float(f.get("A0", np.nan)))
        P0.append(float(f.get("P0", np.nan)))
    if not cells:
        raise MeshError(f"{path}: the mesh has no cells ({len(faces)} face records, none of "
                        "them an inner face); a mesh needs at least one")
    used = np.unique(np.concatenate([np.asarray(c) for c in cells]))
    if len(used) != len(x):  # erased or stray vertices: drop them, renumber
        remap = -np.ones(len(x), np.int64)
        remap[used] = np.arange(len(used))
        x, pull = x[used], pull[used]
        cells = [list(remap[c]) for c in cells]
    try:
        tissue = Tissue.from_polygons(x, cells, cell_type=np.array(ctype, np.int8),
                                      vertex_pull=pull, m_init=m_init)
    except MeshError as err:
        raise MeshError(f"{path}: {err}") from None
    if "l0" in mesh:
        tissue.l0[:] = float(mesh["l0"])
    if return_extras:
        return tissue, {"A0": np.array(A0), "P0": np.array(P0),
                        "l0": float(mesh.get("l0", np.nan))}
    return tissue


def write_ajm_json(tissue: Tissue, path, A0: float = 3 * 3 ** 0.5 / 2, P0: float = 6.0):
    """Write a tissue in the reference code's JSON format (with its outer face)."""
    offsets, cv = tissue.cell_csr()
    deg = tissue.vertex_degree()
    bnd = tissue.vertex_boundary()
    nbrs = [[] for _ in range(tissue.n_vertices)]
    for a, b in tissue.edge_vertices():
        nbrs[a].append(int(b))
        nbrs[b].append(int(a))
    names = {-1: "left", 1: "right", 0: "regular"}
    verts = [{"id": i, "r": [float(p[0]), float(p[1])], "type": names[int(tissue.vertex_pull[i])],
              "boundary": bool(bnd[i]), "coordination": int(deg[i]), "neighbours": nbrs[i],
              "erased": False, "constraint": "none"} for i, p in enumerate(tissue.x)]
    faces = [{"id": c, "vertices": [int(v) for v in cv[offsets[c]:offsets[c + 1]]],
              "type": CELL_TYPES[int(tissue.cell_type[c])], "outer": False,
              "A0": A0, "P0": P0, "nsides": int(offsets[c + 1] - offsets[c])}
             for c in range(tissue.n_cells)]
    out_he = np.flatnonzero(tissue.he_face < 0)
    h = int(out_he[0])
    loop = []
    while True:
        loop.append(int(tissue.he_origin[h]))
        h = int(tissue.he_next[h])
        if h == out_he[0]:
            break
    faces.append({"id": tissue.n_cells, "vertices": loop, "type": CELL_TYPES[CellType.PASSIVE],
                  "outer": True, "A0": 0.0, "P0": 0.0, "nsides": len(loop)})
    Path(path).write_text(json.dumps({"mesh": {"vertices": verts, "faces": faces,
                                               "l0": 1.0}}, indent=1))
