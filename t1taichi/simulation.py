"""The simulation: a tissue on the device, the run loop, the protocol, observers.

Examples
--------
>>> from t1taichi.mesh import hexagonal_patch
>>> from t1taichi import Simulation, ModelParams, RunOptions
>>> sim = Simulation(hexagonal_patch(), ModelParams(beta=0.8, f_pull=0.15),
...                  options=RunOptions(arch="cpu", seed=1))
>>> sim.run(steps=100)
>>> sim.step, round(sim.t, 6)
(100, 1.0)
>>> frame = sim.snapshot()
>>> frame["x"].shape == (sim.tissue.n_vertices, 2)
True
"""

from __future__ import annotations

import time
from collections.abc import Iterable

import numpy as np

from t1taichi import __version__
from t1taichi.clock import Clock
from t1taichi.config import ModelParams, Protocol, RunOptions
from t1taichi.events import EventLog
from t1taichi.mesh import Tissue
from t1taichi.observers import Observer, ProgressObserver, Schedule

__all__ = ["Simulation", "Observer"]


class Simulation:
    """A tissue simulated on a Taichi device.

    Parameters
    ----------
    tissue : Tissue
        The initial mesh (copied; the simulation owns its host mirror ``sim.tissue``).
    params : ModelParams
        Model parameters (SPEC §2).
    protocol : Protocol
        The two-phase protocol used by :meth:`run_protocol` (SPEC §4).
    options : RunOptions
        Arch, precision, engine, seed, integrator, guards.
    cell_params : dict of str to (C,) arrays, optional
        Per-cell overrides of ``kappa``, ``gamma``, ``A0``, ``P0``, ``beta`` (β is the
        activity used in phase 2).
    observers : iterable of Observer
        Fired after steps on their trigger.
    scene : dict, optional
        Description of the scene (name, source) written into output files.
    copies : (cell_copy (C,) int, seeds (n,) int), optional
        An ensemble packed in one mesh (:mod:`t1taichi.sweep.ensemble`): the copy of every
        cell (copies hold consecutive cell ranges) and each copy's noise seed. Each copy then
        evolves exactly as it would alone with its seed. Default: one copy, seed
        ``options.seed``.

    Attributes
    ----------
    renumbering : Renumbering or None
        Where ``options.layout`` renumbered the mesh (:mod:`t1taichi.mesh.layout`; large
        meshes by default): the input index of each cell, vertex and junction of
        ``sim.tissue``, its snapshots and files; None where the input numbering is kept.

    Notes
    -----
    The order of operations within one step: :mod:`t1taichi.engine.device`.

    Time is ``t = t_phase_start + (step − step_phase_start) · dt`` (never accumulated).
    Phase 1 (pulling) runs with β = 0 and l0 frozen; phase 2 with activity and
    viscoelasticity on.  A new simulation starts in phase 1.
    """

    def __init__(self, tissue: Tissue, params: ModelParams | None = None,
                 protocol: Protocol | None = None, options: RunOptions | None = None, *,
                 cell_params: dict | None = None, observers: Iterable[Observer] = (),
                 scene: dict | None = None, copies=None):
        from t1taichi.engine.device import DeviceTissue
        from t1taichi.t1pass import T1Pass

        self.params = params or ModelParams()
        self.protocol = protocol or Protocol()
        self.options = options or RunOptions()
        self.scene = dict(scene or {})
        tissue = tissue.copy()
        tissue.validate()
        tissue, self.renumbering, cell_params = self._layout(tissue, cell_params, copies)
        if self.protocol.dt_min is not None:
            from t1taichi.errors import ConfigError

            if self.options.noise_substeps != 1:
                raise ConfigError(f"noise_substeps = {self.options.noise_substeps} cannot be "
                                  "combined with an adaptive step (dt_min is set): its noise "
                                  "path is refined by the step itself; leave noise_substeps = 1")
            if copies is not None:
                raise ConfigError("an adaptive step (dt_min is set) cannot run a packed "
                                  "ensemble: its copies would share every step's dt, unlike "
                                  "lone runs; run them alone ([sweep] pack = 1)")
        self.clock = Clock(dt=self.protocol.tick(1))
        self.t1pass = T1Pass(self.params, enabled=self.options.topology,
                             validate=self.options.validate_topology)
        self.device = DeviceTissue(tissue, self.params, self.options, self.clock, self.t1pass,
                                   cell_params=cell_params, copies=copies)
        self._bulk_limits = self._adaptive_bulk_limits()
        self.device.set_grid(self._grid(1))
        self.wall_time = 0.0
        self._dt_warned = False
        self.schedule = Schedule()
        for obs in observers:
            self.add_observer(obs)

    def _layout(self, tissue, cell_params, copies):
        """The mesh in the numbering ``options.layout`` asks for (with its renumbering or
        None, and the per-cell overrides in that numbering)."""
        from t1taichi.engine.device import SERIAL_MAX_CELLS
        from t1taichi.mesh.layout import spatial_order

        layout = self.options.layout
        if layout == "auto":
            layout = ("spatial" if copies is None and tissue.n_cells > SERIAL_MAX_CELLS
                      else "input")
        if layout == "input":
            return tissue, None, cell_params
        if copies is not None:
            from t1taichi.errors import ConfigError

            raise ConfigError('layout = "spatial" cannot renumber a packed ensemble (its '
                              'copies hold consecutive cell ranges); use layout = "input"')
        tissue, order = spatial_order(tissue)
        cell_params = {name: (np.asarray(values)[order.cells]
                              if np.shape(values) == (tissue.n_cells,)
                              else values)  # a bad shape is the device's error to report
                       for name, values in (cell_params or {}).items()}
        return tissue, order, cell_params

    # --- state ----------------------------------------------------------------------------
    @property
    def tissue(self) -> Tissue:
        """The host mirror of the mesh, with the collapses the device holds performed on it
        first (:meth:`~t1taichi.engine.device.DeviceTissue.settle`).  A run leaves them on
        the device, where their backward splits cost no host entry."""
        self.device.settle()
        return self.device.tissue

    state = property(lambda self: self.device.state, doc="The device state (Taichi fields).")
    cell_params = property(lambda self: self.device.cell_params,
                           doc="Per-cell parameters, dict of str to (C,) float64 arrays.")
    step = property(lambda self: self.clock.step, doc="Steps taken (phase 1 included).")
    phase = property(lambda self: self.clock.phase, doc="1 (pulling) or 2 (activity).")
    dt = property(lambda self: self.clock.dt, doc="The time step of the current phase (t*).")
    t = property(lambda self: self.clock.t,
                 doc="Simulated time (t*), ``t_phase_start + (step − step_phase_start) · dt``.")
    engine = property(lambda self: self.device.engine,
                      doc='The step engine in use, "serial" or "parallel".')
    rt = property(lambda self: self.device.rt, doc="The Taichi runtime of this process.")
    features = property(lambda self: self.device.features,
                        doc="The compile-time feature set of the current phase.")

    events = property(lambda self: self.device.events,
                      lambda self, log: setattr(self.device, "events", log),
                      doc="The topology events so far (an EventLog).")
    observers = property(lambda self: self.schedule.observers,
                         lambda self, obs: setattr(self.schedule, "observers", list(obs)),
                         doc="The attached observers (a list; removing one detaches it).")

    def set_phase(self, phase: int, dt: float | None = None) -> None:
        """Switch to phase 1 (pull: β = 0, l0 frozen) or 2 (activity, viscoelasticity).

        ``dt``: a fixed time step for this phase instead of the protocol's steps."""
        from t1taichi.engine.adaptive import StepGrid

        self.device.take_level_counts()  # the steps of the phase that ends
        self.clock.start_phase(phase, self.protocol.tick(phase) if dt is None else dt)
        self.device.set_grid(self._grid(phase) if dt is None else StepGrid(tick=float(dt)))

    def _grid(self, phase: int):
        """The protocol's time steps in ``phase`` (:func:`t1taichi.engine.adaptive.grid_for`)."""
        from t1taichi.engine.adaptive import grid_for

        return grid_for(self.protocol, self.params, self.options, phase,
                        self._bulk_limits[phase - 1])

    def _adaptive_bulk_limits(self) -> tuple[float, float]:
        """The vertex stability limits 2ζ/λ_max of the initial tissue without and with
        activity (t*), which cap an adaptive step in phases 1 and 2 (inf for fixed steps and
        for tissues beyond ``stability.MAX_LANCZOS_VERTICES``).  They come from the scene's
        initial state, not the current one, so that a resumed run chooses the same steps."""
        import math

        from t1taichi.engine import stability

        if self.protocol.dt_min is None or \
                self.tissue.n_vertices > stability.MAX_LANCZOS_VERTICES:
            return math.inf, math.inf
        out = []
        for active in (False, bool(np.any(self.cell_params["beta"] > 0))):
            lam = stability.vertex_lambda_max(self.tissue, self.cell_params, self.params,
                                              active)
            out.append(2.0 * self.params.zeta / lam if lam > 0 else math.inf)
        return out[0], out[1]

    def add_observer(self, obs: Observer) -> None:
        """Attach an observer (its ``start`` runs now)."""
        self.schedule.add(obs, self)

    # --- running --------------------------------------------------------------------------
    def run(self, steps: int | None = None, t: float | None = None,
            progress: bool | str = False) -> None:
        """Advance by ``steps`` steps or by simulated time ``t`` in the current phase.

        With an adaptive protocol (``dt_min`` set) ``steps`` counts ticks of dt_min, and each
        step the device makes covers 1, 2, 4, … of them (:mod:`t1taichi.engine.adaptive`).

        ``progress``: a progress bar (:class:`~t1taichi.observers.ProgressObserver`), with
        this label when a string.

        Raises
        ------
        SimulationError
            When a stability guard fires; the state is then the last good one (also
            handed to the observers).
        """
        if (steps is None) == (t is None):
            raise ValueError("give exactly one of steps= or t=")
        steps = int(round(t / self.dt)) if steps is None else int(steps)
        if steps < 0:
            raise ValueError(f"steps = {steps} is negative")
        bar, tps = None, self.protocol.ticks_per_step
        if progress and steps:  # 100 updates, on steps of dt (an adaptive step never ends
            every = min(self.options.batch_steps, max(1, steps // (100 * tps)))  # between)
            every *= tps
            bar = ProgressObserver(progress if isinstance(progress, str) else "run", self,
                                   steps, every=every)
            self.add_observer(bar)
        target, start = self.step + steps, time.perf_counter()
        # frames-only observers get their frames from the engine's frame ring, so batches
        # need not end at their steps (t1taichi.observers)
        ring = self.schedule.ring_every() if self.device.rings else 0
        try:
            while self.step < target:
                n = min(target - self.step, self.options.batch_steps * tps,
                        self.schedule.steps_to_next(self.step, ring=ring > 0))
                trip = self.device.advance(n, ring)
                self.schedule.fire_frames(self, self.device.take_ring_frames())
                if trip is not None:
                    self._stop(trip)
                self.schedule.fire(self)
            self._check_local_dt()
            if bar is not None:
                bar(self)
        finally:
            self.wall_time += time.perf_counter() - start
            if bar is not None:
                self.schedule.remove(bar)
                bar.close()

    def run_protocol(self, progress: bool = False) -> None:
        """Phase 1 for ``t_pull`` then phase 2 for ``t_active`` (SPEC §4).

        The last state of each phase is handed to every observer that has not seen it (a
        phase whose steps are not a multiple of an observer's ``every`` still ends on file).
        """
        pr, clock = self.protocol, self.clock
        if self.phase == 1:
            left = pr.n_pull_steps() - (clock.step - clock.step0)
            if left > 0:
                self.run(steps=left, progress=progress and "pull")
                self.schedule.fire(self, final=True)
            self.set_phase(2)
        left = pr.n_active_steps(self.params) - (clock.step - clock.step0)
        if left > 0:
            self.run(steps=left, progress=progress and "active")
            self.schedule.fire(self, final=True)

    def _check_local_dt(self) -> None:
        """Warn once if dt was above a tense junction's local stability limit in this run."""
        limit = self.device.take_local_dt_limit()
        if limit < self.dt and not self._dt_warned:
            from t1taichi.engine.guards import warn_local_dt

            self._dt_warned = True
            warn_local_dt(self.dt, limit, self.step)

    def _stop(self, trip) -> None:
        """A guard fired: the last good state to the observers, then SimulationError."""
        from t1taichi.engine.guards import guard_error

        error = guard_error(self, trip)
        self.device.settle()
        self.device.clear_flags()
        self.schedule.fire(self, final=True)
        raise error

    def dt_limits(self) -> dict:
        """The linear stability limits of the time step at the current state (t*): dict of
        ``vertex``, ``myosin``, ``rest_length`` (:func:`t1taichi.engine.stability.dt_limits`,
        docs/STABILITY.md)."""
        from t1taichi.engine import stability

        T = self.tensions()  # settles the mesh first
        self.sync_host()
        feat = self.features
        return stability.dt_limits(self.tissue, self.cell_params, self.params, T,
                                   active=feat.active, visco=feat.visco,
                                   integrator=self.options.integrator)

    def step_sizes(self, phase: int | None = None) -> dict[float, int]:
        """How many adaptive steps took each dt (t*) so far, in ``phase`` (default: the
        current one); empty for fixed steps."""
        phase = self.phase if phase is None else phase
        counts = self.device.take_level_counts()[phase - 1]
        tick = self.protocol.tick(phase)
        return {tick * 2**k: int(n) for k, n in enumerate(counts) if n}

    def warm_up_topology(self) -> None:
        """Compile the kernels of a T1 pass now rather than at the first T1 (benchmarks)."""
        self.device.warm_up_topology()

    # --- reading the state (none of these changes it) -------------------------------------
    def sync_host(self) -> dict:
        """Copy x, l0 and myosin from the device into the host mirror ``self.tissue``
        (:meth:`t1taichi.engine.device.DeviceTissue.sync_host`)."""
        return self.device.sync_host()

    def forces(self) -> np.ndarray:
        """Total force on every vertex at the current state, (V, 2) in f*."""
        return self.device.refreshed("force", self.tissue.n_vertices)

    def tensions(self) -> np.ndarray:
        """Junction tensions at the current state, (E,) in f*."""
        return self.device.refreshed("tension", self.tissue.n_edges)

    def energy(self) -> float:
        """The energy at the current state with l0 and myosin held fixed (f* a; a numpy
        evaluation, :func:`t1taichi.engine.reference.energy`)."""
        from t1taichi.engine import reference

        self.device.settle()
        self.sync_host()
        return reference.energy(self.tissue, self.cell_params, self.params,
                                active=self.features.active)

    def snapshot(self) -> dict:
        """The full state as numpy arrays: a frame (:mod:`t1taichi.frame`, docs/FORMAT.md)."""
        return self.device.frame()

    def restore(self, frame: dict, events=None) -> None:
        """Continue from a recorded frame of this scene's protocol (``--resume``).

        The state, topology, four-fold records, step, phase and event log are put back exactly,
        so the run continues as if never stopped (bit for bit on the CPU).

        Raises
        ------
        InputError
            If the frame does not belong to this scene (cell types differ) or to this
            protocol (its time does not match its step).
        """
        from t1taichi.errors import InputError

        if not np.array_equal(frame["cell_type"], self.tissue.cell_type):
            raise InputError("the frame to resume from has other cells than this scene "
                             f"({len(frame['cell_type'])} cells vs {self.tissue.n_cells})")
        clock = Clock.resumed(self.protocol, int(frame["step"]), int(frame["phase"]))
        if abs(clock.t - float(frame["t"])) > 1e-9 * max(1.0, abs(clock.t)):
            raise InputError(f"the frame to resume from (step {clock.step}, t = {frame['t']}) "
                             f"does not follow this scene's protocol (expected t = {clock.t})")
        self.clock.__dict__.update(clock.__dict__)  # the device shares this clock
        self.events = EventLog(np.asarray(events) if events is not None else None)
        self.device.grid = self._grid(clock.phase)  # uploaded with the frame
        self.device.load(frame)
        self.schedule.seen(self.step)

    def central_pair(self, tissue: Tissue | None = None):
        """The cells of a hexagonal inclusion's central junction in this simulation's
        numbering (:func:`t1taichi.mesh.central_pair` of ``tissue``, the input mesh before any
        T1, default the current mesh), or None."""
        from t1taichi.mesh import central_pair

        if tissue is None:
            return central_pair(self.tissue)
        pair = central_pair(tissue)
        if pair is None or self.renumbering is None:
            return pair
        return tuple(int(c) for c in self.renumbering.new_cells(pair))

    def config_dict(self) -> dict:
        """The resolved configuration (written into output files)."""
        return {
            "model": self.params.to_dict(),
            "protocol": self.protocol.to_dict(),
            "options": self.options.to_dict(),
            "seed": self.options.seed,
            "scene": self.scene,
            "engine": self.engine,
            "t1taichi_version": __version__,
        }

    def close(self) -> None:
        """Close every observer and give the device state back to the pool."""
        self.schedule.close()
        self.device.release()
