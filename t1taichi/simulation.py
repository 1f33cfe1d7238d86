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

import math
import time
import weakref
from collections.abc import Iterable

import numpy as np

from t1taichi import __version__
from t1taichi.config import CELL_TYPES, ModelParams, Protocol, RunOptions
from t1taichi.engine import runtime
from t1taichi.errors import SimulationError
from t1taichi.events import EventLog
from t1taichi.mesh import Tissue

__all__ = ["Simulation", "Observer"]

#: Below this many cells the serial multi-step kernel is faster on a CPU (TAICHI_NOTES).
SERIAL_MAX_CELLS = 20_000
#: The parallel engine reads the halt flag after this many launched steps.
PARALLEL_CHECK_EVERY = 32


class Observer:
    """Base of writers, renderers and loggers fired on the integer step.

    Subclasses set ``every`` (fire after a step when ``sim.step % every == 0``) and implement
    ``__call__(sim)``; ``start(sim)`` runs once before the first step of a ``run`` that
    includes the observer, ``close()`` at the end of the simulation's life.
    """

    every: int = 1

    def start(self, sim: Simulation) -> None:  # noqa: B027 - optional hook
        """Called once when attached."""

    def __call__(self, sim: Simulation) -> None:
        raise NotImplementedError

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release resources."""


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

    Notes
    -----
    Order of operations within one step (the reference code's, SPEC §7):

    0. topology: when the device flagged a junction shorter than l_T1 that may collapse, or
       an unstable four-fold vertex, the host collapses / splits (T1 pass) and the step is
       redone on the new topology;
    1. cell areas, perimeters and myosin pools at the current positions;
    2. junction lengths and tensions;
    3. four-fold vertex tests;
    4. vertex forces; stability guards;
    5. positions x += dt F / ζ;
    6. myosin with the tensions of 2 and the pools of 1; rest lengths with the lengths at the
       new positions (phase 2 only);
    7. ``step += 1``; observers whose trigger matches the new step fire.

    Time is ``t = t_phase_start + (step − step_phase_start) · dt`` (never accumulated).
    Phase 1 (pulling) runs with β = 0 and l0 frozen; phase 2 with activity and
    viscoelasticity on.  A new simulation starts in phase 1.
    """

    def __init__(self, tissue: Tissue, params: ModelParams | None = None,
                 protocol: Protocol | None = None, options: RunOptions | None = None, *,
                 cell_params: dict | None = None, observers: Iterable[Observer] = (),
                 scene: dict | None = None, copies=None):
        from t1taichi.topology import TopologyPass

        self.params = params or ModelParams()
        self.protocol = protocol or Protocol()
        self.options = options or RunOptions()
        self.scene = dict(scene or {})
        self.tissue = tissue.copy()
        self.tissue.validate()
        self.rt = runtime.init(self.options.arch, self.options.precision, self.options.threads)
        n_cells = self.tissue.n_cells
        if self.options.engine == "auto":
            serial = self.rt.arch == "cpu" and n_cells <= SERIAL_MAX_CELLS
            self.engine = "serial" if serial else "parallel"
        else:
            self.engine = self.options.engine
        self._cell_params = self._resolve_cell_params(cell_params)
        self._packed = copies is not None
        self._topology_cache = None   # see _topology_arrays
        self._copies = self._resolve_copies(copies)
        self.events = EventLog()
        self.observers: list[Observer] = []
        self.step = 0
        self.phase = 1
        self._phase_step0 = 0
        self._phase_t0 = 0.0
        self._dt = self.protocol.pull_dt
        self.wall_time = 0.0
        self._parked_at_start = None  # read_parked() at the start of the batch, if any
        self._last_fired: dict[int, int] = {}
        self.topology = TopologyPass(self.params, enabled=self.options.topology,
                                     validate=self.options.validate_topology)
        self._allocate(max_sides=max(12, int(self.tissue.cell_nsides().max()) + 4),
                       ff_capacity=max(16, self.tissue.n_edges // 16))
        for obs in observers:
            self.add_observer(obs)

    # --- set-up ---------------------------------------------------------------------------
    def _resolve_cell_params(self, overrides):
        ctype = self.tissue.cell_type
        out = {}
        for name in ("kappa", "gamma", "A0", "P0", "beta"):
            table = np.array([self.params.per_type(t)[name] for t in CELL_TYPES])
            out[name] = table[ctype].astype(np.float64)
        for name, values in (overrides or {}).items():
            if name not in out:
                raise ValueError(f"cell_params has unknown key {name!r}: accepted "
                                 f"{', '.join(out)}")
            values = np.asarray(values, np.float64)
            if values.shape != (self.tissue.n_cells,) or not np.all(np.isfinite(values)):
                raise ValueError(f"cell_params[{name!r}] must be {self.tissue.n_cells} finite "
                                 f"values, got shape {values.shape}")
            out[name] = values.copy()
        return out

    def _resolve_copies(self, copies):
        n = self.tissue.n_cells
        if copies is None:
            return np.zeros(n, np.int32), np.zeros(1, np.int32), np.array([self.options.seed],
                                                                            np.int32)
        cell_copy, seeds = (np.asarray(a) for a in copies)
        if cell_copy.shape != (n,) or np.any(np.diff(cell_copy) < 0) or cell_copy[0] != 0:
            raise ValueError(f"copies: cell_copy must be ({n},) non-decreasing from 0 (copies "
                             "hold consecutive cell ranges)")
        ncopy = int(cell_copy[-1]) + 1
        if seeds.shape != (ncopy,):
            raise ValueError(f"copies: {ncopy} copies need {ncopy} seeds, got {seeds.shape}")
        offsets = np.searchsorted(cell_copy, np.arange(ncopy)).astype(np.int32)
        return cell_copy.astype(np.int32), offsets, seeds.astype(np.int32)

    def _allocate(self, max_sides: int, ff_capacity: int) -> None:
        """Take a device state with sufficient capacities from the pool, upload everything."""
        from t1taichi.engine.state import POOL

        t = self.tissue
        old = getattr(self, "state", None)
        self.state = POOL.acquire(t.n_vertices, t.n_edges, t.n_cells, max_sides, ff_capacity)
        if old is not None:
            POOL.release(old)
        if getattr(self, "_finalizer", None) is not None:
            self._finalizer.detach()
        # the state goes back to the pool when this simulation is garbage-collected
        self._finalizer = weakref.finalize(self, POOL.release, self.state)
        self._upload_all()

    def _upload_all(self) -> None:
        from t1taichi.engine import state as st
        from t1taichi.mesh.rules import FOLD_WINDOW

        s, t, p = self.state, self.tissue, self.params
        s.x.from_numpy(_pad(t.x, s.vcap))
        s.l0.from_numpy(_pad(t.l0, s.ecap))
        s.myo.from_numpy(_pad(t.myosin, 2 * s.ecap))
        s.v_touched.from_numpy(np.full(s.vcap, -1, np.int64))
        s.v_short.from_numpy(np.full(s.vcap, -1, np.int64))
        ctrl64 = np.zeros(st.N_CTRL64, np.int64)
        ctrl64[st.STEP] = self.step
        s.ctrl64.from_numpy(ctrl64)
        for name in ("kappa", "gamma", "A0", "P0", "beta"):
            getattr(s, f"c_{name}").from_numpy(_pad(self._cell_params[name], s.ccap))
        cell_copy, offsets, seeds = self._copies
        s.c_copy.from_numpy(_pad(cell_copy, s.ccap))
        s.copy_off.from_numpy(_pad(offsets, s.ccap))
        s.copy_seed.from_numpy(_pad(seeds, s.ccap))
        par = np.zeros(st.N_PAR)
        reference = p.convention == "reference"
        par[st.P_DT] = self._dt
        par[st.P_ZETA] = p.zeta
        par[st.P_KE] = 2.0 * p.k if reference else p.k
        par[st.P_M0] = p.m0
        par[st.P_MPOOL] = p.M
        par[st.P_TAU_M] = p.tau_m
        par[st.P_TAU_V] = p.tau_v
        par[st.P_TSTAR] = p.T_star
        par[st.P_K0] = p.k0
        par[st.P_ALPHA] = p.alpha
        par[st.P_NOISE] = p.noise
        par[st.P_FPULL] = p.f_pull
        par[st.P_LT1] = p.l_T1
        par[st.P_MAXMOVE] = self.options.max_move
        par[st.P_ACT_HALF] = 0.5 if reference else 1.0
        par[st.P_LSPLIT] = p.split_factor * p.l_T1
        par[st.P_TANCORNER] = math.tan(math.radians(p.min_corner))
        par[st.P_TANFOLD] = math.tan(math.radians(FOLD_WINDOW)) if p.min_corner > 0 else 0.0
        m_abs = float(np.abs(t.myosin).max()) if t.myosin.size else 0.0
        par[st.P_MYOLIM] = self.options.myosin_guard * max(1.0, p.M, p.m0, m_abs)
        s.par.from_numpy(par)
        ipar = np.zeros(st.N_IPAR, np.int32)
        ipar[st.I_ACT_BOTH] = 1 if reference else 0
        ipar[st.I_T1REF] = 1 if p.t1_rule == "reference" else 0
        s.ipar.from_numpy(ipar)
        self._upload_topology()

    def _upload_topology(self) -> None:
        """Write the host mirror's topology (not x, l0, myosin), its live counts and the
        four-fold records into the device; no junction parked, no device event pending.
        (Also what a batch replay starts from: the host mirror is the batch-start topology.)"""
        from t1taichi.engine import state as st
        from t1taichi.topology import upload_patch

        s, t = self.state, self.tissue
        s.he_org.from_numpy(_pad(t.he_origin.astype(np.int32), 2 * s.ecap, -1))
        s.he_face.from_numpy(_pad(t.he_face.astype(np.int32), 2 * s.ecap, -1))
        s.v_out.from_numpy(_pad(t.vertex_outgoing().astype(np.int32), s.vcap, -1))
        s.v_pull.from_numpy(_pad(t.vertex_pull.astype(np.int32), s.vcap))
        s.v_bnd.from_numpy(_pad(t.vertex_boundary().astype(np.int32), s.vcap))
        s.v_deg.from_numpy(_pad(t.vertex_degree().astype(np.int32), s.vcap))
        s.c_he.from_numpy(_pad(t.cell_hedges(s.maxs).astype(np.int32), s.ccap, -1))
        s.c_ns.from_numpy(_pad(t.cell_nsides().astype(np.int32), s.ccap))
        for name in ("e_park", "park_cand"):
            getattr(s, name).from_numpy(np.full(s.ecap, -1, np.int64))
        s.park_pair.from_numpy(np.full(s.ecap, -1, np.int32))
        ctrl = np.zeros(st.N_CTRL, np.int32)
        ctrl[[st.N_V, st.N_E, st.N_C]] = t.n_vertices, t.n_edges, t.n_cells
        s.ctrl.from_numpy(ctrl)
        upload_patch(s, t, self.topology.records, self.step)

    # --- properties -----------------------------------------------------------------------
    @property
    def dt(self) -> float:
        """The time step of the current phase (t*)."""
        return self._dt

    @property
    def t(self) -> float:
        """Simulated time (t*), ``t_phase_start + (step − step_phase_start) · dt``."""
        return self._phase_t0 + (self.step - self._phase_step0) * self._dt

    @property
    def features(self):
        """The compile-time feature set of the current phase."""
        from t1taichi.engine.steppers import Features

        p = self.params
        active = self.phase == 2 and bool(np.any(self._cell_params["beta"] > 0))
        return Features(noise=p.noise > 0, active=active, visco=self.phase == 2,
                        pull=p.f_pull > 0 and bool(np.any(self.tissue.vertex_pull != 0)),
                        topology=self.topology.enabled,
                        exact=self.options.integrator in ("exp", "heun"),
                        heun=self.options.integrator == "heun",
                        substeps=self.options.noise_substeps,
                        device_t1=self.topology.enabled and self.options.device_t1)

    def set_phase(self, phase: int, dt: float | None = None) -> None:
        """Switch to phase 1 (pull: β = 0, l0 frozen) or 2 (activity, viscoelasticity)."""
        if phase not in (1, 2):
            raise ValueError(f"phase = {phase!r} is not accepted: expected 1 or 2")
        from t1taichi.engine.state import P_DT

        self._phase_t0 = self.t
        self._phase_step0 = self.step
        self.phase = phase
        self._dt = float(dt if dt is not None else
                         (self.protocol.pull_dt if phase == 1 else self.protocol.dt))
        self.state.par[P_DT] = self._dt

    def add_observer(self, obs: Observer) -> None:
        """Attach an observer (its ``start`` runs now)."""
        every = int(getattr(obs, "every", 1))
        if every < 1:
            raise ValueError(f"observer {obs!r} has every = {every}: expected >= 1")
        self.observers.append(obs)
        obs.start(self)
        self._last_fired[id(obs)] = self.step  # start() has seen the current state

    # --- running --------------------------------------------------------------------------
    def run(self, steps: int | None = None, t: float | None = None,
            progress: bool | object = False) -> None:
        """Advance by ``steps`` steps or by simulated time ``t`` in the current phase.

        Raises
        ------
        SimulationError
            When a stability guard fires; the state is then the last good one (also
            handed to the observers).
        """
        if (steps is None) == (t is None):
            raise ValueError("give exactly one of steps= or t=")
        if steps is None:
            steps = int(round(t / self._dt))
        steps = int(steps)
        if steps < 0:
            raise ValueError(f"steps = {steps} is negative")
        bar = _progress(progress, steps, self)
        target, t_start = self.step + steps, self.t
        start = time.perf_counter()
        try:
            while self.step < target:
                n = min(target - self.step, self.options.batch_steps, self._steps_to_trigger())
                self._advance(n)
                self._fire_observers()
                if bar is not None:
                    bar.update(self.t - t_start, self.step)
            self._settle()  # the host mirror's topology is the device's again
        finally:
            self.wall_time += time.perf_counter() - start
            if bar is not None:
                bar.close()

    def run_protocol(self, progress: bool = False) -> None:
        """Phase 1 for ``t_pull`` then phase 2 for ``t_active`` (SPEC §4).

        The last state of each phase is handed to every observer that has not seen it (a
        phase whose steps are not a multiple of an observer's ``every`` still ends on file).
        """
        pr = self.protocol
        if self.phase == 1:
            left = pr.n_pull_steps() - (self.step - self._phase_step0)
            if left > 0:
                self.run(steps=left, progress=progress and _Label("pull"))
                self._fire_observers(final=True)
            self.set_phase(2)
        left = pr.n_active_steps(self.params) - (self.step - self._phase_step0)
        if left > 0:
            self.run(steps=left, progress=progress and _Label("active"))
            self._fire_observers(final=True)

    def _steps_to_trigger(self) -> int:
        n = 1 << 62
        for obs in self.observers:
            n = min(n, obs.every - self.step % obs.every)
        return n

    def _fire_observers(self, final: bool = False) -> None:
        """Call the observers due at this step (``final``: every one that has not seen it)."""
        for obs in self.observers:
            due = final or self.step % obs.every == 0
            if due and self._last_fired.get(id(obs)) != self.step:
                self._last_fired[id(obs)] = self.step
                obs(self)

    def _advance(self, n: int) -> None:
        """Advance up to n steps, handling topology halts and guard errors."""
        from t1taichi.engine import state as st
        from t1taichi.engine import steppers

        goal = self.step + n
        while self.step < goal:
            # a batch starts with cleared flags and a backup of x, l0 and myosin; its topology
            # is the host mirror's plus the junctions the device holds collapsed, which
            # _handle_error parks again to replay from it
            self._drain_events()
            s = self.state  # a T1 pass may have moved the simulation to a larger state
            self._parked_at_start = s.read_parked() if int(s.ctrl[st.N_PARK]) else None
            start = self.step
            feat = self.features
            want = goal - self.step
            if self.engine == "serial":
                steppers.run_serial(s, feat, want)  # one launch, the batch start included
            else:
                steppers.begin_batch(s)
                for i in range(want):
                    steppers.step_parallel(s, feat)
                    if (i + 1) % PARALLEL_CHECK_EVERY == 0 and s.ctrl[st.HALT] != 0:
                        break
            self.step = int(s.ctrl64[st.STEP])
            halt = int(s.ctrl[st.HALT])
            if halt & st.HALT_ERROR:
                self._handle_error(start, feat)
            self._drain_events()  # HALT_REDO alone: nothing else to do, the step is redone
            if halt & (st.HALT_COLLAPSE | st.HALT_SPLIT):
                self._topology_pass(halt)

    def _drain_events(self) -> None:
        """Append the device's event records (collapses and backward splits it made itself,
        :mod:`t1taichi.engine.flicker`) to the log and empty the buffer."""
        from t1taichi.engine import state as st

        s = self.state
        n = int(s.ctrl[st.N_EV])
        if n == 0:
            return
        ev = s.read_events(n)
        s.ctrl[st.N_EV] = 0
        t = self._phase_t0 + (ev["step"] - self._phase_step0) * self._dt
        for i in range(n):
            kind, vertex, *cells = (int(v) for v in ev["ints"][i])
            self.events.append(step=int(ev["step"][i]), t=float(t[i]), kind=kind,
                               vertex=vertex, cells=tuple(cells),
                               angle_junction_lost=float(ev["angles"][i, 0]),
                               angle_junction_new=float(ev["angles"][i, 1]))

    def _settle(self) -> bool:
        """Make the host mirror the device's mesh: drain the device events, and perform on the
        host the collapses the device made itself whose four-fold vertices still stand (then
        upload them: no junction is parked afterwards).  Returns whether there were any."""
        from t1taichi.engine import state as st

        s = self.state
        self._drain_events()
        if int(s.ctrl[st.N_PARK]) == 0:
            return False
        parked = s.read_parked()
        self.sync_host()
        self._materialize(parked, parked[:0])
        return True

    def _materialize(self, parked: np.ndarray, rest: np.ndarray) -> None:
        """Perform on the host mirror (x from the device) some of the collapses the device
        holds (``read_parked`` rows) and upload them; ``rest``: the others."""
        self._apply(self.topology.materialize(self.tissue, parked, self._merged_x(parked)),
                    pending=rest)

    def _merged_x(self, parked: np.ndarray) -> np.ndarray:
        """The positions of parked junctions' four-fold vertices (their first ends on the
        device), from the host mirror's x."""
        return self.tissue.x[self.tissue.he_origin[2 * parked["junction"]]].copy()

    def _apply(self, patch, pending=None) -> None:
        """Upload a T1 pass's patch, or reallocate when the device state is too small.

        ``pending``: the collapses the device holds that the host mirror lacks (``read_parked``
        rows; default: all the device holds).  A reallocated state starts from the host
        mirror, so they join it first (none was in the way of the pass: their indices stand).
        """
        from t1taichi.engine import state as st
        from t1taichi.topology import upload_patch

        for ev in patch.events:
            self.events.append(**ev)
        if patch.fits(self.state):
            upload_patch(self.state, self.tissue, self.topology.records, self.step, patch)
        else:
            if pending is None and int(self.state.ctrl[st.N_PARK]):
                pending = self.state.read_parked()
            if pending is not None and len(pending):
                patch = self.topology.materialize(self.tissue, pending, self._merged_x(pending))
            self._allocate(max_sides=max(self.state.maxs, patch.max_sides + 4),
                           ff_capacity=max(self.state.ffcap, 2 * patch.n_records))

    def _topology_pass(self, halt: int) -> None:
        """One host entry: the device state back, the T1 pass on the host mirror, its patch
        (or, when the device state is too small for the result, a larger state) uploaded.
        Of the collapses the device holds itself, those due a forward split or in the way of
        the pass are performed on the host first, and the step is redone (the device flags
        again what is still due); the others stay on the device."""
        from t1taichi.engine import state as st
        from t1taichi.topology import pinch_keep

        s = self.state
        self._drain_events()
        parked = s.read_parked() if int(s.ctrl[st.N_PARK]) else None
        dyn = self.sync_host()
        if halt & st.HALT_COLLAPSE:
            nc = self.tissue.n_cells
            dyn["keep"] = pinch_keep(s.c_pinch.to_numpy()[:nc], s.c_pinch_far.to_numpy()[:nc],
                                     dyn["length"], self.params.l_T1)
        if parked is not None:
            need = self.topology.parked_in_the_way(self.tissue, parked, dyn, halt)
            if need.any():
                self._materialize(parked[need], parked[~need])
                return
            dyn["parked"] = parked["junction"]
        self._apply(self.topology.apply(self.tissue, dyn, halt, self.step, self.t))

    def _clear_flags(self) -> None:
        from t1taichi.engine import steppers

        steppers.clear_flags(self.state)

    def _handle_error(self, batch_start: int, feat) -> None:
        """Put back the last good state, hand it to the observers, raise SimulationError."""
        from t1taichi.engine import flicker, steppers
        from t1taichi.engine import state as st

        s = self.state
        kind = int(s.ctrl[st.ERR_KIND])
        elem = int(s.ctrl[st.ERR_ELEM])
        bad = int(s.ctrl64[st.ERR_STEP])
        name = next(n for bit, n in st.ERR_NAMES.items() if kind & bit)
        dt = self._dt
        if name in ("nan", "jump", "crossing") and bad == self.step:
            good = self.step  # found before anything moved
        elif bad >= batch_start:
            # back to the batch start: its topology is the host mirror's plus the junctions
            # parked then, its x, l0, myosin the backups; events are made again
            self._upload_topology()
            if self._parked_at_start is not None:
                p = np.sort(self._parked_at_start, order=["step", "junction"])
                flicker.repark(s, p["junction"], p["step"], p["angle"])
            steppers.restore(s)
            self.step = batch_start
            s.ctrl64[st.STEP] = batch_start
            if bad > batch_start:
                self._clear_flags()
                if self.engine == "serial":
                    steppers.run_serial(s, feat, bad - batch_start)
                else:
                    for _ in range(bad - batch_start):
                        steppers.step_parallel(s, feat)
                self.step = int(s.ctrl64[st.STEP])
            good = self.step
        else:
            good = self.step  # the state the batch started from is itself bad
        # what happened, from the forces at the kept state (found before the move)
        f = self.forces() if name in ("jump", "crossing") else None
        step_len = dt / self.params.zeta
        limit = self.options.max_move * self.params.l_T1
        local = None  # the dt that the failing element itself would need
        if name == "jump":
            moves = step_len * np.hypot(f[:, 0], f[:, 1])
            elem = int(np.nanargmax(moves))
            move = float(moves[elem])
            local = 0.8 * dt * limit / move
            what = (f"vertex {elem} would move {move:.3g} a in one step (limit "
                    f"max_move·l_T1 = {limit:.3g} a)")
        elif name == "crossing":
            self.sync_host()
            ev = self.tissue.edge_vertices()
            lv = self.tissue.x[ev[:, 1]] - self.tissue.x[ev[:, 0]]
            rel = step_len * (f[ev[:, 1]] - f[ev[:, 0]])
            dots = np.einsum("ij,ij->i", lv, lv + rel)
            elem = int(np.argmin(dots))
            length = float(np.hypot(*lv[elem]))
            closing = float(-(rel[elem] @ lv[elem]) / max(length, 1e-300))
            local = 0.5 * dt * length / closing if closing > 0 else dt / 4
            what = (f"the ends of junction {elem} (length {length:.3g} a) would cross in one "
                    f"step (they close by {closing:.3g} a)")
            if length < self.params.l_T1:
                what += ("; it is shorter than l_T1 and may not collapse (a side of a "
                         "triangle, both ends on the boundary, or topology off: "
                         "docs/MODEL.md), so a smaller dt only delays this if it keeps "
                         "contracting")
        elif name == "nan":
            what = f"the force on vertex {elem} is NaN" if bad == good else \
                f"cell {elem} has a NaN area"
        elif name == "inverted":
            what = f"cell {elem} inverted (area <= 0)"
        else:
            what = f"myosin of junction {elem} diverged"
        limits = self._safe_dt_limits()
        suggested, binding = _suggest(dt, name, local, limits, self.options.integrator)
        hint = ""
        if binding:
            hint = "; linear stability at this state: " + ", ".join(
                f"{k.replace('_', ' ')} dt < {limits[k]:.3g}" for k in binding)
            if self.options.integrator == "euler" and (
                    "myosin" in binding or "rest_length" in binding):
                # the exponential updates: no rest-length limit, a far weaker myosin one
                alt = dict(limits, rest_length=math.inf)
                try:
                    with np.errstate(all="ignore"):
                        alt["myosin"] = self._myosin_limit("exp")
                except Exception:  # as in _safe_dt_limits
                    alt["myosin"] = math.inf
                alt_dt, _ = _suggest(dt, "any", local, alt, "exp")
                if all(v >= dt for v in alt.values()) and local is None:
                    hint += f"; or use integrator='exp', stable at dt = {dt:g} by these limits"
                elif alt_dt > 2 * suggested:
                    hint += f"; or use integrator='exp' with dt <= {alt_dt:.3g}"
        hint += " (docs/STABILITY.md)"
        self._settle()
        self._clear_flags()
        for obs in self.observers:
            if self._last_fired.get(id(obs)) != self.step:
                self._last_fired[id(obs)] = self.step
                obs(self)
        raise SimulationError(
            f"step {bad} (t = {self._phase_t0 + (bad - self._phase_step0) * dt:.6g}): {what}; "
            f"the last good state (step {good}) is kept; try dt <= {suggested:.3g} "
            f"(now {dt:g}){hint}", step=bad, kind=name, element=elem,
            suggested_dt=suggested)

    def _safe_dt_limits(self) -> dict:
        """:meth:`dt_limits` at the kept state, or {} where it cannot be evaluated."""
        try:
            with np.errstate(all="ignore"):
                limits = self.dt_limits()
        except Exception:  # a diagnostic must not mask the guard's error
            return {}
        return {k: v for k, v in limits.items() if not math.isnan(v)}

    def _myosin_limit(self, integrator: str) -> float:
        from t1taichi.engine import stability

        return stability.myosin_dt_limit(self.tissue, self.tensions(), self.params, integrator)

    def dt_limits(self) -> dict:
        """The linear stability limits of the time step at the current state (t*).

        Forward Euler (and the other integrators' explicit parts) is stable while dt stays
        below each of these (docs/STABILITY.md):

        * ``vertex``: 2ζ/λ_max, λ_max the largest eigenvalue of the Hessian of the energy
          (l0 and myosin frozen) in the vertex positions;
        * ``myosin``: Euler 2τ_m/max_C λ_max(𝟙𝟙ᵀ + z_C diag F(T_e)) over the cells; the
          exponential update's own (much weaker) limit with ``integrator="exp"``/``"heun"``;
        * ``rest_length``: 2τ_v for Euler in phase 2, otherwise inf.

        Returns
        -------
        dict of str to float
            ``inf`` where a subsystem sets no limit; ``vertex`` is NaN for tissues larger than
            :data:`t1taichi.engine.stability.MAX_LANCZOS_VERTICES` vertices.
        """
        from t1taichi.engine import stability

        T = self.tensions()  # settles the mesh first
        self.sync_host()
        feat = self.features
        return stability.dt_limits(self.tissue, self._cell_params, self.params, T,
                                   active=feat.active, visco=feat.visco,
                                   integrator=self.options.integrator)

    def warm_up_topology(self) -> None:
        """Compile the kernels of a T1 pass now rather than at the first T1 (benchmarks; the
        patch that compiles the upload is empty: it rewrites what the device already holds)."""
        from t1taichi.topology import upload_patch

        self.sync_host()
        upload_patch(self.state, self.tissue, self.topology.records, self.step)

    # --- reading the state ----------------------------------------------------------------
    def sync_host(self) -> dict:
        """Copy x, l0 and myosin from the device into the host mirror ``self.tissue``.

        Returns
        -------
        dict
            Everything the same single copy brought back
            (:meth:`~t1taichi.engine.state.DeviceState.read_dynamic`): also the junction
            lengths ``length`` (E,) of the last tension evaluation and the last four-fold
            decisions ``ff_pair`` (K,), ``ff_dir`` (K, 2), which the T1 pass uses.
        """
        t = self.tissue
        return self._mirror(self.state.read_dynamic(t.n_vertices, t.n_edges,
                                                    len(self.topology.records)))

    def _refresh_and_sync(self) -> dict:
        """:meth:`_refresh` and :meth:`sync_host` in one kernel launch."""
        from t1taichi.engine import steppers

        s, feat, t = self.state, self.features, self.tissue

        def pack(out, nv, ne, nk):
            steppers.refresh_and_pack(s, feat, out, nv, ne, nk)

        return self._mirror(s.read_dynamic(t.n_vertices, t.n_edges, len(self.topology.records),
                                           pack=pack))

    def _mirror(self, dyn: dict) -> dict:
        t = self.tissue
        t.x[:] = dyn["x"]
        t.l0[:] = dyn["l0"]
        t.myosin[:] = dyn["myosin"]
        return dyn

    def _refresh(self) -> None:
        from t1taichi.engine import steppers

        steppers.refresh(self.state, self.features)  # clears the flags as well

    def forces(self) -> np.ndarray:
        """Total force on every vertex at the current state, (V, 2) in f*."""
        self._settle()
        self._refresh()
        return self.state.force.to_numpy()[: self.tissue.n_vertices].astype(np.float64)

    def tensions(self) -> np.ndarray:
        """Junction tensions at the current state, (E,) in f*."""
        self._settle()
        self._refresh()
        return self.state.tension.to_numpy()[: self.tissue.n_edges].astype(np.float64)

    def energy(self) -> float:
        """E = Σ_C [κ/2 (A − A0)² + Γ/2 (P − P0)²] + Σ_e [k_e/2 (l − l0)² + T_act,e l_e]
        at the current state (f* a), with l0 and myosin held fixed; its negative gradient is
        the force without the external pull (a numpy evaluation, independent of the
        kernels)."""
        from t1taichi.engine import reference

        self._settle()
        self.sync_host()
        return reference.energy(self.tissue, self._cell_params, self.params,
                                active=self.features.active)

    def snapshot(self) -> dict:
        """The full state as numpy arrays (the frame format of docs/FORMAT.md).

        Keys: ``x (V,2)``, ``f_ext (V,2)``, ``vertex_pull (V,)``, ``cell_offsets (C+1,)``,
        ``cell_vertices``, ``cell_type (C,)``, ``edge_vertices (E,2)``, ``edge_cells (E,2)``
        (−1 for the outside), ``l0 (E,)``, ``myosin (E,2)`` aligned with ``edge_cells``,
        ``tension (E,)``, four-fold records ``ff_vertex (K,)``, ``ff_cells (K,2)``,
        ``ff_myosin (K,2)``, ``ff_l0 (K,)``, and ``t``, ``step``, ``phase``; a packed ensemble
        (``copies=``) adds ``cell_copy (C,)``, every cell's copy.
        """
        self._settle()
        dyn = self._refresh_and_sync()
        t = self.tissue
        offsets, verts, edge_vertices, edge_cells = self._topology_arrays()
        f_ext = np.zeros((t.n_vertices, 2))
        if self.features.pull:
            f_ext[:, 0] = t.vertex_pull * self.params.f_pull
        frame = {
            "x": t.x.copy(),
            "f_ext": f_ext,
            "vertex_pull": t.vertex_pull.astype(np.int8),
            "cell_offsets": offsets.copy(),
            "cell_vertices": verts.copy(),
            "cell_type": t.cell_type.astype(np.int8),
            "edge_vertices": edge_vertices.copy(),
            "edge_cells": edge_cells.copy(),
            "l0": t.l0.copy(),
            "myosin": t.myosin.reshape(-1, 2).copy(),
            "tension": dyn["tension"].astype(np.float64),
            "t": float(self.t),
            "step": int(self.step),
            "phase": int(self.phase),
        }
        frame.update(self.topology.snapshot_records())
        if self._packed:
            frame["cell_copy"] = self._copies[0].copy()
        return frame

    def _topology_arrays(self) -> tuple[np.ndarray, ...]:
        """The frame's cell CSR (offsets int64, vertices int32) and edge arrays (int32), kept
        while the half-edge arrays they come from are unchanged (comparing them costs a
        fraction of rebuilding the CSR)."""
        t = self.tissue
        key = (t.cell_he, t.he_next, t.he_origin, t.he_face)
        cached = self._topology_cache
        if cached is None or not all(np.array_equal(a, b)
                                     for a, b in zip(cached[0], key, strict=True)):
            offsets, verts = t.cell_csr()
            arrays = (offsets.astype(np.int64), verts.astype(np.int32),
                      t.edge_vertices().astype(np.int32), t.edge_cells().astype(np.int32))
            self._topology_cache = cached = (tuple(a.copy() for a in key), arrays)
        return cached[1]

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
        self.tissue = Tissue.from_arrays(
            frame["x"], frame["edge_vertices"], frame["edge_cells"], frame["cell_offsets"],
            frame["cell_vertices"], frame["cell_type"], frame["vertex_pull"], frame["l0"],
            frame["myosin"])
        self.topology.load_records(frame)
        self.step = int(frame["step"])
        self.phase = int(frame["phase"])
        pr = self.protocol
        if self.phase == 1:
            self._phase_step0, self._phase_t0, self._dt = 0, 0.0, pr.pull_dt
        else:
            n1 = pr.n_pull_steps()
            self._phase_step0, self._phase_t0, self._dt = n1, 0.0 + n1 * pr.pull_dt, pr.dt
        if abs(self.t - float(frame["t"])) > 1e-9 * max(1.0, abs(self.t)):
            raise InputError(f"the frame to resume from (step {self.step}, t = {frame['t']}) "
                             f"does not follow this scene's protocol (expected t = {self.t})")
        self.events = EventLog(np.asarray(events) if events is not None else None)
        self._allocate(max_sides=max(self.state.maxs, int(self.tissue.cell_nsides().max()) + 4),
                       ff_capacity=max(self.state.ffcap, 2 * len(self.topology.records)))
        self._last_fired = {id(obs): self.step for obs in self.observers}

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
        for obs in self.observers:
            obs.close()
        if self._finalizer is not None:
            self._finalizer()


def _suggest(dt: float, name: str, local: float | None, limits: dict, integrator: str):
    """A dt that would work after a guard error, and the limits below dt that bind.

    ``local`` is what the failing element itself needs (jump, crossing); ``limits`` are the
    linear stability limits at the kept state.  The suggestion is the smallest of ``local``
    and, for each limit below dt (for a myosin error: the myosin limit alone), 0.9 of it —
    of half of it for Euler myosin, where the update then decays without overshoot (an
    overshoot to low myosin makes a slack junction slacker and F(T) larger still); dt/4
    where none applies.
    """
    binding = [k for k, v in limits.items() if math.isfinite(v) and v < dt]
    safety = {"myosin": 0.45 if integrator == "euler" else 0.9}
    candidates = [] if local is None else [local]
    for k in (["myosin"] if name == "myosin" else binding):
        candidates.append(safety.get(k, 0.9) * limits.get(k, math.inf))
    suggested = min(candidates) if candidates else math.inf
    if not (0 < suggested < dt):
        suggested = dt / 4.0
    return suggested, binding


def _pad(a: np.ndarray, n: int, fill=0) -> np.ndarray:
    """``a`` padded along axis 0 to length n with ``fill``."""
    a = np.asarray(a)
    if len(a) == n:
        return np.ascontiguousarray(a)
    out = np.full((n,) + a.shape[1:], fill, dtype=a.dtype)
    out[: len(a)] = a
    return out


class _Label(str):
    """A progress-bar label (truthy)."""


def _progress(progress, steps, sim):
    """A :class:`~t1taichi.progress.PhaseProgress` for ``steps`` steps, or ``None``."""
    if not progress or steps == 0:
        return None
    from t1taichi.progress import PhaseProgress

    label = progress if isinstance(progress, str) else "run"
    return PhaseProgress(label, total_t=steps * sim.dt)
