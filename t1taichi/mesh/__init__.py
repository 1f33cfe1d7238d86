"""Host-side mesh: the half-edge :class:`Tissue`, its T1 primitives, builders, the reference JSON
format."""

from t1taichi.mesh.hexagonal import central_pair, hex_special_junctions, hexagonal_patch
from t1taichi.mesh.layout import Renumbering, renumber, spatial_order
from t1taichi.mesh.reference_json import authors_mesh_hint, read_ajm_json, write_ajm_json
from t1taichi.mesh.tissue import ACTIVE, BUFFER, CELL_TYPE_NAMES, PASSIVE, MeshError, Tissue
from t1taichi.mesh.topology import (
    CollapseResult,
    SplitResult,
    collapse_action,
    collapse_edge,
    fourfold_arms,
    pairing_cells,
    split_vertex,
)
from t1taichi.mesh.voronoi import random_patch

__all__ = ["Tissue", "MeshError", "PASSIVE", "BUFFER", "ACTIVE", "CELL_TYPE_NAMES",
           "CollapseResult", "SplitResult", "collapse_action", "collapse_edge", "split_vertex",
           "fourfold_arms", "pairing_cells", "hexagonal_patch", "central_pair",
           "hex_special_junctions", "random_patch", "read_ajm_json", "write_ajm_json",
           "authors_mesh_hint", "Renumbering", "renumber", "spatial_order"]
