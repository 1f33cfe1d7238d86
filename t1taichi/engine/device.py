"""A tissue on the device and its host mirror: upload, stepping, read-back, topology changes.

:class:`DeviceTissue` owns the device state (:class:`~t1taichi.engine.state.DeviceState`,
taken from the pool), the host mirror of the mesh (a :class:`~t1taichi.mesh.Tissue`), the
per-cell parameters and the T1 pass.  It packs the model parameters into the device, runs
batches of steps with either engine, and does the host side of topology changes: a T1 pass
when the device asks for one (:mod:`t1taichi.t1pass`), the device's own collapses
(:mod:`t1taichi.engine.flicker`) brought into the mirror when they are in the way or when the
mirror must be the device's mesh again ("settling").  The run loop
(:class:`~t1taichi.simulation.Simulation`) decides how far to step; this class does it.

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
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from t1taichi.clock import Clock
from t1taichi.config import CELL_TYPES, PER_CELL_PARAMS, ModelParams, RunOptions
from t1taichi.engine import state as st
from t1taichi.engine import steppers
from t1taichi.engine.adaptive import StepGrid
from t1taichi.events import EventLog
from t1taichi.mesh import Tissue

__all__ = ["DeviceTissue", "GuardTrip", "pack_params", "SERIAL_MAX_CELLS",
           "PARALLEL_CHECK_EVERY"]

#: Below this many cells the serial multi-step kernel is faster on a CPU (TAICHI_NOTES).
SERIAL_MAX_CELLS = 20_000
#: The parallel engine reads the halt flag after this many launched steps.
PARALLEL_CHECK_EVERY = 32


@dataclass(frozen=True)
class GuardTrip:
    """A stability guard that fired: what, where, and the state kept.

    ``name`` is one of :data:`t1taichi.engine.state.ERR_NAMES`' values, ``element`` the
    device's index of the offending element, ``bad`` the step it fired at and ``good`` the
    step of the state the device now holds (the last good one).
    """

    name: str
    element: int
    bad: int
    good: int


class DeviceTissue:
    """The device state of one simulation with its host mirror.

    Parameters
    ----------
    tissue : Tissue
        The mesh (owned: the caller passes a copy).
    params, options : ModelParams, RunOptions
        Model parameters and run options.
    clock : Clock
        The simulation's clock (shared: stepping advances its ``step``).
    cell_params : dict of str to (C,) arrays, optional
        Per-cell overrides of :data:`t1taichi.config.PER_CELL_PARAMS`.
    copies : (cell_copy (C,) int, seeds (n,) int), optional
        A packed ensemble (:class:`~t1taichi.simulation.Simulation`).
    t1pass : T1Pass
        The host T1 pass (its four-fold records are part of the mesh).
    """

    def __init__(self, tissue: Tissue, params: ModelParams, options: RunOptions, clock: Clock,
                 t1pass, cell_params: dict | None = None, copies=None):
        from t1taichi.engine import runtime

        self.tissue = tissue
        self.params, self.options, self.clock, self.t1pass = params, options, clock, t1pass
        self.events = EventLog()
        self.rt = runtime.init(options.arch, options.precision, options.threads)
        if options.engine == "auto":
            serial = self.rt.arch == "cpu" and tissue.n_cells <= SERIAL_MAX_CELLS
            self.engine = "serial" if serial else "parallel"
        else:
            self.engine = options.engine
        self.cell_params = self._resolve_cell_params(cell_params)
        self.packed = copies is not None
        self.copies = self._resolve_copies(copies)
        self.grid = StepGrid(tick=clock.dt)  # the time steps of the current phase
        #: adaptive steps made at each level (columns) in phases 1 and 2 (rows), up to the last
        #: take_level_counts
        self.level_counts = np.zeros((2, st.MAX_LEVELS + 1), np.int64)
        self.state = None
        self._finalizer = None
        self._topology_cache = None   # see topology_arrays
        self._parked_at_start = None  # read_parked() at the start of the batch, if any
        self._ring: list[tuple[int, dict, int]] = []  # see take_ring_frames
        self.allocate(max_sides=max(12, int(tissue.cell_nsides().max()) + 4),
                      ff_capacity=max(16, tissue.n_edges // 16))

    # --- set-up ---------------------------------------------------------------------------
    def _resolve_cell_params(self, overrides):
        ctype = self.tissue.cell_type
        out = {}
        for name in PER_CELL_PARAMS:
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
            return (np.zeros(n, np.int32), np.zeros(1, np.int32),
                    np.array([self.options.seed], np.int32))
        cell_copy, seeds = (np.asarray(a) for a in copies)
        if cell_copy.shape != (n,) or np.any(np.diff(cell_copy) < 0) or cell_copy[0] != 0:
            raise ValueError(f"copies: cell_copy must be ({n},) non-decreasing from 0 (copies "
                             "hold consecutive cell ranges)")
        ncopy = int(cell_copy[-1]) + 1
        if seeds.shape != (ncopy,):
            raise ValueError(f"copies: {ncopy} copies need {ncopy} seeds, got {seeds.shape}")
        offsets = np.searchsorted(cell_copy, np.arange(ncopy)).astype(np.int32)
        return cell_copy.astype(np.int32), offsets, seeds.astype(np.int32)

    def allocate(self, max_sides: int, ff_capacity: int) -> None:
        """Take a device state with sufficient capacities from the pool, upload everything."""
        from t1taichi.engine.state import POOL

        self.take_level_counts()  # the old state's
        t, old = self.tissue, self.state
        # never below the old state's capacities: collapses shrink the mesh for a while, and
        # the splits that follow grow it back
        keep = (old.vcap, old.ecap, old.ccap) if old is not None else (0, 0, 0)
        self.state = POOL.acquire(max(t.n_vertices, keep[0]), max(t.n_edges, keep[1]),
                                  max(t.n_cells, keep[2]), max_sides, ff_capacity)
        if old is not None:
            POOL.release(old)
        if self._finalizer is not None:
            self._finalizer.detach()
        # the state goes back to the pool when this object is garbage-collected
        self._finalizer = weakref.finalize(self, POOL.release, self.state)
        self.upload_all()

    def release(self) -> None:
        """Give the device state back to the pool."""
        if self._finalizer is not None:
            self._finalizer()

    def upload_all(self) -> None:
        """Write the whole host mirror, the per-cell and model parameters into the device."""
        s, t = self.state, self.tissue
        s.x.from_numpy(_pad(t.x, s.vcap))
        s.l0.from_numpy(_pad(t.l0, s.ecap))
        s.myo.from_numpy(_pad(t.myosin, 2 * s.ecap))
        s.v_touched.from_numpy(np.full(s.vcap, -1, np.int64))
        s.v_short.from_numpy(np.full(s.vcap, -1, np.int64))
        ctrl64 = np.zeros(st.N_CTRL64, np.int64)
        ctrl64[st.STEP] = self.clock.step
        s.ctrl64.from_numpy(ctrl64)
        for name in PER_CELL_PARAMS:
            getattr(s, f"c_{name}").from_numpy(_pad(self.cell_params[name], s.ccap))
        cell_copy, offsets, seeds = self.copies
        s.c_copy.from_numpy(_pad(cell_copy, s.ccap))
        s.copy_off.from_numpy(_pad(offsets, s.ccap))
        s.copy_seed.from_numpy(_pad(seeds, s.ccap))
        m_abs = float(np.abs(t.myosin).max()) if t.myosin.size else 0.0
        par, ipar = pack_params(self.params, self.options, self.grid, m_abs)
        ipar[st.I_COPIES] = len(offsets)
        s.par.from_numpy(par)
        s.ipar.from_numpy(ipar)
        s.lvl.from_numpy(self.grid.level_table(self.params).astype(s.real_dtype))
        s.lvl_count.fill(0)
        self.upload_topology()

    def upload_topology(self) -> None:
        """Write the host mirror's topology (not x, l0, myosin), its live counts and the
        four-fold records into the device; no junction parked, no device event pending.
        (Also what a batch replay starts from: the host mirror is the batch-start topology.)"""
        from t1taichi.engine.patch import upload_patch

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
        upload_patch(s, t, self.t1pass.records, self.clock.step)

    def set_grid(self, grid: StepGrid) -> None:
        """The time steps the kernels use (a fixed dt or adaptive levels), with what is derived
        from them."""
        self.grid = grid
        s = self.state
        for i, value in grid.par(self.params).items():
            s.par[i] = value
        for i, value in grid.ipar().items():
            s.ipar[i] = value
        s.lvl.from_numpy(grid.level_table(self.params).astype(s.real_dtype))

    def load(self, frame: dict) -> None:
        """Replace the mesh by that of ``frame`` (a snapshot), four-fold records included, and
        upload everything (into a larger state when needed)."""
        self.tissue = tissue = Tissue.from_arrays(
            frame["x"], frame["edge_vertices"], frame["edge_cells"], frame["cell_offsets"],
            frame["cell_vertices"], frame["cell_type"], frame["vertex_pull"], frame["l0"],
            frame["myosin"])
        self.t1pass.load_records(frame)
        self.allocate(max_sides=max(self.state.maxs, int(tissue.cell_nsides().max()) + 4),
                      ff_capacity=max(self.state.ffcap, 2 * len(self.t1pass.records)))

    @property
    def features(self) -> steppers.Features:
        """The compile-time feature set of the current phase."""
        p, o = self.params, self.options
        active = self.clock.phase == 2 and bool(np.any(self.cell_params["beta"] > 0))
        return steppers.Features(
            noise=p.noise > 0, active=active, visco=self.clock.phase == 2,
            pull=p.f_pull > 0 and bool(np.any(self.tissue.vertex_pull != 0)),
            topology=self.t1pass.enabled, exact=o.integrator in ("exp", "heun"),
            heun=o.integrator == "heun", substeps=o.noise_substeps,
            device_t1=self.t1pass.enabled and o.device_t1, adaptive=self.grid.adaptive,
            packed=self.packed)

    # --- stepping -------------------------------------------------------------------------
    def advance(self, n: int, ring_every: int = 0) -> GuardTrip | None:
        """Advance up to ``n`` steps, handling topology halts; on a guard error, go back to
        the last good state and return what fired (``None``: all ``n`` steps were made).

        ``ring_every`` > 0: the serial engine keeps the frames of the steps that are multiples
        of it in its frame ring as it goes (where it cannot, its batch ends after such a step);
        :meth:`take_ring_frames` hands them out.  Ignored by the parallel engine and by
        adaptive or packed runs, whose batches end at those steps instead (the caller's ``n``).
        """
        clock = self.clock
        goal = clock.step + n
        if not self.rings:
            ring_every = 0
        while clock.step < goal:
            # a batch starts with cleared flags and a backup of x, l0 and myosin; its topology
            # is the host mirror's plus the junctions the device holds collapsed, which
            # _back_to_good parks again to replay from it
            self.drain_events()
            s = self.state  # a T1 pass may have moved the simulation to a larger state
            self._parked_at_start = s.read_parked() if int(s.ctrl[st.N_PARK]) else None
            start, feat = clock.step, self.features
            self._run_steps(feat, goal - clock.step, ring_every)
            clock.step = int(s.ctrl64[st.STEP])
            if ring_every:
                self._take_ring(s)
            halt = int(s.ctrl[st.HALT])
            if halt & st.HALT_ERROR:
                trip = self._back_to_good(start, feat)
                self._ring = [r for r in self._ring if r[0] <= clock.step]
                return trip
            self.drain_events()  # HALT_REDO alone: nothing else to do, the step is redone
            if halt & (st.HALT_COLLAPSE | st.HALT_SPLIT):
                self._topology_pass(halt)
            elif not halt and ring_every and clock.step < goal:
                return None  # a frame the ring could not take: the caller takes it now
        return None

    @property
    def rings(self) -> bool:
        """Whether :meth:`advance` can keep frames in the frame ring (serial engine, fixed
        steps, one run)."""
        return self.engine == "serial" and not self.grid.adaptive and not self.packed

    def _take_ring(self, s) -> None:
        """Read the frames the last batch wrote into the ring (all before any topology change
        on the device or the host since the batch began: the host mirror's topology, the log's
        events so far)."""
        n = int(s.ctrl[st.RING_N])
        if n:
            t = self.tissue
            n_events, same = len(self.events), self._frame_constants()
            self._ring.extend((step, self._frame(dyn, step, same), n_events)
                              for step, dyn in s.read_ring(n, t.n_vertices, t.n_edges))

    def take_ring_frames(self) -> list[tuple[int, dict, int]]:
        """The frames kept in the ring since the last call, oldest first, and forget them:
        ``(step, frame, n_events)``, ``frame`` as :meth:`frame` gives it and ``n_events`` the
        length of the event log at that step."""
        ring, self._ring = self._ring, []
        return ring

    def _run_steps(self, feat, n: int, ring_every: int = 0) -> None:
        """One batch of up to ``n`` steps (it stops early on a halt)."""
        s = self.state
        if self.engine == "serial":
            steppers.run_serial(s, feat, n, ring_every)  # one launch, the batch start included
            return
        # n ticks take at most n steps; an adaptive run reaches the goal in fewer (the steps
        # launched after it do nothing)
        goal = self.clock.step + n
        steppers.begin_batch(s)
        for i in range(n):
            steppers.step_parallel(s, feat, goal)
            if (i + 1) % PARALLEL_CHECK_EVERY == 0 and (
                    s.ctrl[st.HALT] != 0 or (feat.adaptive and s.ctrl64[st.STEP] >= goal)):
                break

    def _back_to_good(self, batch_start: int, feat) -> GuardTrip:
        """After a guard error: the device back at the last good state (the batch replayed
        from its start up to the step before the bad one)."""
        from t1taichi.engine import flicker

        s, clock = self.state, self.clock
        kind = int(s.ctrl[st.ERR_KIND])
        elem = int(s.ctrl[st.ERR_ELEM])
        bad = int(s.ctrl64[st.ERR_STEP])
        name = next(n for bit, n in st.ERR_NAMES.items() if kind & bit)
        if bad >= batch_start and not (name in ("nan", "jump", "crossing", "local_dt")
                                       and bad == clock.step):
            # back to the batch start: its topology is the host mirror's plus the junctions
            # parked then, its x, l0, myosin the backups; events are made again
            self.upload_topology()
            if self._parked_at_start is not None:
                p = np.sort(self._parked_at_start, order=["step", "junction"])
                flicker.repark(s, p["junction"], p["step"], p["angle"])
            steppers.restore(s)
            clock.step = batch_start
            s.ctrl64[st.STEP] = batch_start
            if bad > batch_start:
                self._run_steps(feat, bad - batch_start)
                clock.step = int(s.ctrl64[st.STEP])
        # otherwise the error was found before anything moved, or the batch start is bad
        return GuardTrip(name, elem, bad, clock.step)

    def take_level_counts(self) -> np.ndarray:
        """``level_counts`` with the device's counts since the last call added to the current
        phase's row (call it before the phase changes and before the state is replaced)."""
        s = self.state
        if self.grid.adaptive and s is not None:
            self.level_counts[self.clock.phase - 1] += s.lvl_count.to_numpy()
            s.lvl_count.fill(0)
        return self.level_counts

    def take_local_dt_limit(self) -> float:
        """The smallest local vertex stability limit ζ l/T below dt that a junction reached
        since the last call (t*; inf: none), and forget it."""
        s = self.state
        limit = float(s.par[st.P_DT_LOCAL])
        if limit != math.inf:
            s.par[st.P_DT_LOCAL] = math.inf
        return limit

    def clear_flags(self) -> None:
        """Clear the device's halt and error flags."""
        steppers.clear_flags(self.state)

    # --- topology on the host -------------------------------------------------------------
    def drain_events(self) -> None:
        """Append the device's event records (collapses and backward splits it made itself,
        :mod:`t1taichi.engine.flicker`) to the log and empty the buffer."""
        s = self.state
        n = int(s.ctrl[st.N_EV])
        if n == 0:
            return
        ev = s.read_events(n)
        s.ctrl[st.N_EV] = 0
        t = self.clock.time_of(ev["step"])
        for i in range(n):
            kind, vertex, *cells = (int(v) for v in ev["ints"][i])
            self.events.append(step=int(ev["step"][i]), t=float(t[i]), kind=kind,
                               vertex=vertex, cells=tuple(cells),
                               angle_junction_lost=float(ev["angles"][i, 0]),
                               angle_junction_new=float(ev["angles"][i, 1]))

    def settle(self) -> bool:
        """Make the host mirror the device's mesh: drain the device events, and perform on the
        host the collapses the device made itself whose four-fold vertices still stand (then
        upload them: no junction is parked afterwards).  Returns whether there were any."""
        s = self.state
        self.drain_events()
        if int(s.ctrl[st.N_PARK]) == 0:
            return False
        parked = s.read_parked()
        t = self.tissue
        s.read_for_pass(t.x, t.l0, t.myosin, len(self.t1pass.records), collapses=False)
        self._materialize(parked, parked[:0])
        return True

    def _materialize(self, parked: np.ndarray, rest: np.ndarray) -> None:
        """Perform on the host mirror (x from the device) some of the collapses the device
        holds (``read_parked`` rows) and upload them; ``rest``: the others."""
        self._apply(self.t1pass.materialize(self.tissue, parked, self._merged_x(parked)),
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
        from t1taichi.engine.patch import upload_patch

        for ev in patch.events:
            self.events.append(**ev)
        if patch.fits(self.state):
            upload_patch(self.state, self.tissue, self.t1pass.records, self.clock.step, patch)
        else:
            changed = [patch]
            if pending is None and int(self.state.ctrl[st.N_PARK]):
                pending = self.state.read_parked()
            if pending is not None and len(pending):
                patch = self.t1pass.materialize(self.tissue, pending, self._merged_x(pending))
                changed.append(patch)
            self.allocate(max_sides=max(self.state.maxs, patch.max_sides + 4),
                          ff_capacity=max(self.state.ffcap, 2 * patch.n_records))
            # the new state is the host mirror; its vertices that this step changed are marked
            # as the patches mark them (a vertex changes once per step)
            for p in changed:
                upload_patch(self.state, self.tissue, self.t1pass.records, self.clock.step, p)

    def _topology_pass(self, halt: int) -> None:
        """One host entry: the device state back, the T1 pass on the host mirror, its patch
        (or, when the device state is too small for the result, a larger state) uploaded.
        Of the collapses the device holds itself, those due a forward split or in the way of
        the pass are performed on the host first, and the step is redone (the device flags
        again what is still due); the others stay on the device."""
        s, t = self.state, self.tissue
        self.drain_events()
        parked = s.read_parked() if int(s.ctrl[st.N_PARK]) else None
        # the mirror's x, l0 and myosin, and the junctions due with the ends pinched corners'
        # sides keep (a junction the crossing guard found reaching zero length within the
        # step collapses at its midpoint)
        dyn = s.read_for_pass(t.x, t.l0, t.myosin, len(self.t1pass.records),
                              collapses=bool(halt & st.HALT_COLLAPSE))
        if parked is not None:
            need = self.t1pass.parked_in_the_way(self.tissue, parked, dyn, halt)
            if need.any():
                self._materialize(parked[need], parked[~need])
                return
            dyn["parked"] = parked["junction"]
        self._apply(self.t1pass.apply(self.tissue, dyn, halt, self.clock.step, self.clock.t))

    def warm_up_topology(self) -> None:
        """Compile the kernels of a T1 pass now rather than at the first T1 (the patch that
        compiles the upload is empty: it rewrites what the device already holds)."""
        from t1taichi.engine.patch import upload_patch

        self.sync_host()
        upload_patch(self.state, self.tissue, self.t1pass.records, self.clock.step)

    # --- reading the state ----------------------------------------------------------------
    def sync_host(self) -> dict:
        """Copy x, l0 and myosin from the device into the host mirror.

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
                                                    len(self.t1pass.records)))

    def refresh_and_sync(self) -> dict:
        """Geometry, tensions and forces at the current state, then :meth:`sync_host`, in one
        kernel launch (the mesh settled first)."""
        self.settle()
        s, feat, t = self.state, self.features, self.tissue

        def pack(out, nv, ne, nk):
            steppers.refresh_and_pack(s, feat, out, nv, ne, nk)

        return self._mirror(s.read_dynamic(t.n_vertices, t.n_edges, len(self.t1pass.records),
                                           pack=pack))

    def _mirror(self, dyn: dict) -> dict:
        t = self.tissue
        t.x[:] = dyn["x"]
        t.l0[:] = dyn["l0"]
        t.myosin[:] = dyn["myosin"]
        return dyn

    def refreshed(self, name: str, n: int) -> np.ndarray:
        """The first ``n`` rows of device field ``name`` (``"force"``, ``"tension"``) after
        geometry, tensions and forces were evaluated at the current (settled) state."""
        self.settle()
        steppers.refresh(self.state, self.features)
        return getattr(self.state, name).to_numpy()[:n].astype(np.float64)

    def frame(self) -> dict:
        """The full state as numpy arrays (:meth:`~t1taichi.simulation.Simulation.snapshot`)."""
        dyn = self.refresh_and_sync()
        t = self.tissue
        return self._frame({"x": t.x.copy(), "l0": t.l0.copy(),
                            "myosin": t.myosin.reshape(-1, 2).copy(),
                            "tension": dyn["tension"].astype(np.float64)},
                           self.clock.step, self._frame_constants())

    def _frame_constants(self) -> dict:
        """The arrays of a frame that only a topology change or the phase changes (new
        arrays: the frames of one batch of the frame ring share them)."""
        t = self.tissue
        offsets, verts, edge_vertices, edge_cells = self.topology_arrays()
        f_ext = np.zeros((t.n_vertices, 2))
        if self.features.pull:
            f_ext[:, 0] = t.vertex_pull * self.params.f_pull
        same = {
            "f_ext": f_ext,
            "vertex_pull": t.vertex_pull.astype(np.int8),
            "cell_offsets": offsets.copy(),
            "cell_vertices": verts.copy(),
            "cell_type": t.cell_type.astype(np.int8),
            "edge_vertices": edge_vertices.copy(),
            "edge_cells": edge_cells.copy(),
        }
        same.update(self.t1pass.snapshot_records())
        if self.packed:
            same["cell_copy"] = self.copies[0].copy()
        return same

    def _frame(self, dyn: dict, step: int, same: dict) -> dict:
        """The frame at ``step`` of the current phase: the dynamic state ``dyn`` (``x``,
        ``l0``, ``myosin`` (E, 2), ``tension``: float64 arrays the frame keeps) and the arrays
        of :meth:`_frame_constants` (kept too), in the order of docs/FORMAT.md."""
        frame = {"x": dyn["x"], "f_ext": same["f_ext"], "vertex_pull": same["vertex_pull"],
                 "cell_offsets": same["cell_offsets"], "cell_vertices": same["cell_vertices"],
                 "cell_type": same["cell_type"], "edge_vertices": same["edge_vertices"],
                 "edge_cells": same["edge_cells"], "l0": dyn["l0"], "myosin": dyn["myosin"],
                 "tension": dyn["tension"], "t": float(self.clock.time_of(step)),
                 "step": int(step), "phase": int(self.clock.phase)}
        frame.update((k, v) for k, v in same.items() if k not in frame)
        return frame

    def topology_arrays(self) -> tuple[np.ndarray, ...]:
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


def pack_params(p: ModelParams, options: RunOptions, grid: StepGrid, myosin_max: float):
    """The device's real and integer parameter vectors (``par``, ``ipar``).

    ``grid``: the time steps; ``myosin_max`` is the largest |myosin| of the initial state (it
    sets the myosin guard).
    """
    from t1taichi.mesh.rules import FOLD_WINDOW

    par = np.zeros(st.N_PAR)
    reference = p.convention == "reference"
    for i, value in grid.par(p).items():
        par[i] = value
    par[st.P_ZETA] = p.zeta
    par[st.P_KE] = 2.0 * p.k if reference else p.k
    par[st.P_M0] = p.m0
    par[st.P_MPOOL] = p.M
    par[st.P_TAU_M] = p.tau_m
    par[st.P_RTAU_M] = 1.0 / p.tau_m
    par[st.P_TAU_V] = p.tau_v
    par[st.P_TSTAR] = p.T_star
    par[st.P_K0] = p.k0
    par[st.P_ALPHA] = p.alpha
    par[st.P_NOISE] = p.noise
    par[st.P_FPULL] = p.f_pull
    par[st.P_LT1] = p.l_T1
    par[st.P_MAXMOVE] = options.max_move
    par[st.P_ACT_HALF] = 0.5 if reference else 1.0
    par[st.P_LSPLIT] = p.split_factor * p.l_T1
    par[st.P_TANCORNER] = math.tan(math.radians(p.min_corner))
    par[st.P_TANFOLD] = math.tan(math.radians(FOLD_WINDOW)) if p.min_corner > 0 else 0.0
    par[st.P_MYOLIM] = options.myosin_guard * max(1.0, p.M, p.m0, myosin_max)
    par[st.P_DT_LOCAL] = math.inf
    ipar = np.zeros(st.N_IPAR, np.int32)
    for i, value in grid.ipar().items():
        ipar[i] = value
    ipar[st.I_ACT_BOTH] = 1 if reference else 0
    ipar[st.I_T1REF] = 1 if p.t1_rule == "reference" else 0
    ipar[st.I_LOCAL_HALT] = 1 if options.local_dt == "error" else 0
    return par, ipar


def _pad(a: np.ndarray, n: int, fill=0) -> np.ndarray:
    """``a`` padded along axis 0 to length n with ``fill``."""
    a = np.asarray(a)
    if len(a) == n:
        return np.ascontiguousarray(a)
    out = np.full((n,) + a.shape[1:], fill, dtype=a.dtype)
    out[: len(a)] = a
    return out
