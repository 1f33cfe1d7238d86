"""Trajectory input and output: the HDF5 recorder and reader (schema in ``docs/FORMAT.md``).

Modules: :mod:`~t1taichi.io.schema` (schema version, frame layout, the file's design),
:mod:`~t1taichi.io.recorder` (the writer) with :mod:`~t1taichi.io.config_attr` (the stored
configuration), :mod:`~t1taichi.io.trajectory` (the reader), :mod:`~t1taichi.io.filecheck`
(superblock checks both run before HDF5 opens a file) and :mod:`~t1taichi.io.vtk` (ParaView
export).
"""

from t1taichi.io.recorder import Recorder
from t1taichi.io.trajectory import Trajectory, open_trajectory

__all__ = ["Recorder", "Trajectory", "open_trajectory"]
