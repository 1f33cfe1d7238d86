"""Exceptions raised by the mesh package."""


class MeshError(ValueError):
    """A mesh is invalid, or a topology operation is not allowed on it.

    The message names the offending cell, vertex or junction and says what was
    expected.  Raised by the constructors and ``validate()`` of
    :class:`~t1taichi.mesh.halfedge.Tissue`, by its topology primitives (which then
    leave the tissue unchanged) and by the mesh file readers.
    """
