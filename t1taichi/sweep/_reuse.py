"""Reuse of device states across the points of one worker process (sweep throughput).

Every :class:`~t1taichi.simulation.Simulation` allocates new Taichi fields, and every kernel
that takes the state as a template argument is instantiated again for them: measured on the
2-core development machine, a 46-cell point costs ≈ 1.7 s of kernel instantiation with
Taichi's offline cache warm and ≈ 15 s with it cold, against ≈ 0.05 s of stepping.  Giving a
finished point's :class:`~t1taichi.engine.state.DeviceState` to the next simulation of the same
capacities reuses the kernels already instantiated for it.

This works because ``Simulation._upload_all`` writes every field that a step reads before
writing it (tests/sweep/test_reuse.py checks rows bit for bit against fresh states).  It
belongs in the engine (a state pool behind ``Simulation._allocate``); until then this subclass
keeps it inside the sweep package.
"""

from __future__ import annotations

from collections import OrderedDict

from t1taichi.simulation import Simulation

__all__ = ["PooledSimulation", "pooled_simulation", "release"]

#: Distinct capacities kept per process (least recently used dropped first).
POOL_SIZE = 4
#: capacities -> [DeviceState, the simulation using it or None]
_POOL: OrderedDict = OrderedDict()


class PooledSimulation(Simulation):
    """A :class:`~t1taichi.simulation.Simulation` that takes its device state from a
    per-process pool: the state of a released simulation of the same capacities, else a new
    one.  Call :func:`release` when done with it."""

    def _allocate(self, max_sides: int, ff_capacity: int) -> None:
        from t1taichi.engine.state import DeviceState

        t = self.tissue
        key = (t.n_vertices, t.n_edges, t.n_cells, int(max_sides), int(ff_capacity))
        release(self)  # a capacity change or a restore: give back the state held so far
        entry = _POOL.get(key)
        if entry is None or entry[1] is not None:  # none yet, or in use by another
            entry = [DeviceState(*key), None]
            if key not in _POOL:
                _POOL[key] = entry
        entry[1] = self
        if key in _POOL:
            _POOL.move_to_end(key)
        while len(_POOL) > POOL_SIZE:
            _POOL.popitem(last=False)
        self.state = entry[0]
        self._upload_all()


def release(sim) -> None:
    """Return the pooled state of ``sim`` (no-op for other simulations)."""
    for entry in _POOL.values():
        if entry[1] is sim:
            entry[1] = None


def pooled_simulation(scene, observers=()) -> PooledSimulation:
    """``scene.simulation(observers)`` with a pooled device state."""
    return PooledSimulation(scene.tissue, scene.params, scene.protocol, scene.options,
                            cell_params=scene.cell_params, observers=observers,
                            scene=scene.info())
