"""Trajectory input and output: the HDF5 recorder and reader (schema in ``docs/FORMAT.md``)."""

from t1taichi.io.hdf5 import Recorder, Trajectory, open_trajectory

__all__ = ["Recorder", "Trajectory", "open_trajectory"]
