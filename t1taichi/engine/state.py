"""Device state: Taichi fields grouped by role, with capacities and live counts.

The state is a plain container (STYLE §2): it holds fields and copies between them and numpy;
all physics lives in :mod:`t1taichi.engine.physics`.  Layout (SPEC §2, docs/MESH.md):

* vertex dynamics: ``x`` (positions, a), ``force`` (f*), ``x_bak`` (batch-start backup);
* vertex topology: ``v_out`` (up to 4 outgoing half-edges, CCW), ``v_pull`` (−1/0/+1),
  ``v_bnd`` (1 on the boundary), ``v_deg``, ``v_touched`` (last step a topology change
  touched the vertex), ``v_short`` (last step a junction shorter than l_T1 ended at the
  four-fold vertex);
* junction state: ``l0`` (a), ``myo`` (per half-edge), their backups, ``length``, ``tension``;
* junction topology: ``he_org``, ``he_face`` (half-edges ``2e``, ``2e+1`` of junction e),
  ``e_keep`` (the end a collapse of e keeps when e is a pinched corner's shorter side, of a
  cell or of the outline; −1 otherwise; written by every step's tension loop),
  ``e_onext``/``e_oprev`` (a boundary junction's next and previous sides of the outline,
  computed at each batch start);
* cells: ``c_he`` (CCW half-edges, padded), ``c_ns``, per-cell parameters ``c_kappa``,
  ``c_gamma``, ``c_A0``, ``c_P0``, ``c_beta``, derived ``c_area``, ``c_perim``, ``c_mact``,
  ``c_press`` (κ (A − A0)), ``c_ptens`` (Γ (P − P0)),
  ``c_pinch``/``c_pinch_far`` (a pinched corner's shorter side and its far end),
  ``c_touched`` (the last step a device collapse or split changed the cell); ensemble copies
  ``c_copy`` (each cell's), ``copy_off`` (each copy's first cell), ``copy_seed``,
  ``copy_hstep`` (the step part of its noise keys, :func:`t1taichi.engine.rng.start_step`);
* four-fold vertices: ``ff_v``, stored ``ff_cells``, ``ff_myo``, ``ff_l0``, the step each was
  made ``ff_born`` and the device's decision ``ff_pair``/``ff_dir``/``ff_growth``;
* device-side collapses (:mod:`t1taichi.engine.flicker`): ``e_park`` (the step a junction was
  parked by a collapse on the device, −1 live), ``park_row`` (its first end's outgoing row
  before), ``park_angle``,
  ``park_cand`` (this step's candidates), ``park_pair``/``park_dir`` (a
  backward split due), and per block of 64 junctions or cells ``blk_cand``, ``blk_unpark``,
  ``blk_parked``, ``blk_touched`` (which blocks those loops visit);
  the event buffer ``ev_int`` (kind, vertex, 4 cells), ``ev_step``, ``ev_angle`` (lost, new);
* control: ``ctrl`` (live counts, halt and error flags), ``ctrl64`` (step counter, error
  step), ``par`` (real parameters), ``ipar`` (integer parameters).

:meth:`DeviceState.read_dynamic` brings the dynamic state back in one kernel launch (rather than
a ``to_numpy`` per field, ≈ 0.25 ms each), for snapshots; a T1 pass takes
:meth:`DeviceState.read_for_pass` (x, l0 and myosin straight into the host mirror, the junctions
due as a list) and :meth:`DeviceState.read_parked` (the parked junctions as a list).
"""

import gc

import numpy as np
import taichi as ti

from t1taichi.engine import rng, runtime

# ctrl indices: live counts, halt and error flags; junctions parked by device collapses, device
# events waiting for the host, this step's device topology work (DEV_* bits), whether a cell
# has a pinched corner this step; this step's level (t1taichi.engine.adaptive)
(N_V, N_E, N_C, N_FF, HALT, ERR_KIND, ERR_ELEM, N_PARK, N_EV, DEV, PINCHED, LEVEL,
 RING_N, N_CTRL) = range(14)
# RING_N: frames the last batch of the serial engine wrote into the frame ring (``ring``)
DEV_PARK, DEV_UNPARK = 1, 2
# junctions or cells per block of the flicker marks (blk_*): 2**MARK_SHIFT
MARK_SHIFT = 6
MARK_BLOCK = 1 << MARK_SHIFT
# copy kernels run serially on a CPU below this many vertices (DeviceState.serial_copies)
SERIAL_COPY_MAX = 100_000
# ctrl64 indices: the step counter, the step of a guard error, the start of the last step made
STEP, ERR_STEP, PREV_STEP, N_CTRL64 = range(4)
# HALT bits (HALT_REDO: nothing for the host but to drain the device events and redo the step:
# the event buffer is full, or the crossing guard asked a four-fold vertex to split first)
HALT_ERROR, HALT_COLLAPSE, HALT_SPLIT, HALT_REDO = 1, 2, 4, 8
# ERR_KIND bits
ERR_NAN, ERR_INVERTED, ERR_JUMP, ERR_MYOSIN, ERR_CROSS, ERR_LOCAL_DT = 1, 2, 4, 8, 16, 32
ERR_NAMES = {ERR_NAN: "nan", ERR_INVERTED: "inverted", ERR_JUMP: "jump",
             ERR_MYOSIN: "myosin", ERR_CROSS: "crossing", ERR_LOCAL_DT: "local_dt"}
# par indices (real parameters)
(P_DT, P_ZETA, P_KE, P_M0, P_MPOOL, P_TAU_M, P_TAU_V, P_TSTAR, P_K0, P_ALPHA, P_NOISE,
 P_FPULL, P_LT1, P_MAXMOVE, P_ACT_HALF, P_LSPLIT, P_MYOLIM, P_TANCORNER, P_TANFOLD,
 P_DECAY_M, P_DECAY_V, P_DT_LOCAL, P_TICK, P_DT_CAP, P_SAFETY, P_MOVE, P_LIM, P_FMAX,
 P_DTZ, P_HIT, P_RTAU_M, N_PAR) = range(32)
# P_DECAY_M, P_DECAY_V: exp(−dt/τ_m), exp(−dt/τ_v), set with P_DT (engine.adaptive.StepGrid);
# P_DTZ: dt/ζ, what every move and move guard reads, computed from P_DT at each batch start
# (physics.set_mobility), and by an adaptive step once it chose dt;
# P_DT_LOCAL: the smallest local vertex limit ζ l/T below dt seen (inf: none), read by the host;
# adaptive steps (engine.adaptive): P_TICK = dt_min, P_DT_CAP the host's cap, P_SAFETY, the
# largest move P_MOVE, this step's smallest local limit P_LIM and largest force P_FMAX, and
# the soonest a shrinking junction reaches l_T1 at the current rates, P_HIT; P_RTAU_M = 1/τ_m
# ipar indices (integer parameters): I_LEVELS = K (dt = dt_min · 2**K), the level of dt_max
# I_LOCAL_HALT: a step above a local limit is an error (RunOptions.local_dt = "error");
# I_COPIES: the number of ensemble copies (1 for a lone run)
I_ACT_BOTH, I_T1REF, I_LEVELS, I_MAX_LEVEL, I_LOCAL_HALT, I_COPIES, N_IPAR = range(7)

#: Levels of an adaptive step (``Protocol.MAX_LEVELS``): dt_min = dt / 2**12 at most.
MAX_LEVELS = 12
#: Up to this many outgoing half-edges per vertex (degree 4 only while four-fold).
MAX_DEGREE = 4
#: Capacity of the device's topology event buffer (drained by the host after every batch).
EVENT_CAPACITY = 4096
#: Columns of the device event buffer's integer rows: kind, vertex, four cells.
EV_INTS = 6
#: Most frames the serial engine keeps in its frame ring during one batch, and most floats
#: the ring holds (8 MB in f64: 64 frames up to ≈ 10³ cells, 6 of 10⁴, 3 of 2·10⁴ cells, the
#: serial engine's largest); a frame is x, l0, myosin and tension at the live counts
#: (:func:`ring_stride`).
RING_SLOTS = 64
RING_MAX_FLOATS = 1 << 20


def ring_stride(n_vertices: int, n_edges: int) -> int:
    """Floats of one frame in the ring: x (V, 2), l0 (E,), myosin (2E,), tension (E,)."""
    return 2 * int(n_vertices) + 4 * int(n_edges)


def blocks(n: int) -> int:
    """Blocks of ``MARK_BLOCK`` elements that n elements fill (at least one)."""
    return max(1, (int(n) + MARK_BLOCK - 1) >> MARK_SHIFT)


@ti.data_oriented
class DeviceState:
    """Taichi fields of one simulation, allocated with fixed capacities.

    Parameters
    ----------
    n_vertices, n_edges, n_cells : int
        Capacities (T1 transitions conserve the counts, so the initial counts suffice).
    max_sides : int
        Capacity of a cell's side list.
    ff_capacity : int
        Capacity of the four-fold vertex list.
    """

    def __init__(self, n_vertices: int, n_edges: int, n_cells: int, max_sides: int,
                 ff_capacity: int):
        real = runtime.real()
        self.real_dtype = np.float64 if real == ti.f64 else np.float32
        # the copy kernels of a T1 pass run their loops serially on a CPU where the mesh is
        # small: waking the thread pool costs more (≈ 0.1–0.3 ms on a loaded machine) than
        # copying a few 10^4 rows
        self.serial_copies = runtime.current().arch == "cpu" and n_vertices < SERIAL_COPY_MAX
        self.vcap, self.ecap, self.ccap = int(n_vertices), int(n_edges), int(n_cells)
        self.maxs, self.ffcap = int(max_sides), int(ff_capacity)
        vc, ec, cc, fc = self.vcap, self.ecap, self.ccap, self.ffcap
        # vertex dynamics
        self.x = ti.Vector.field(2, real, vc)
        self.x_bak = ti.Vector.field(2, real, vc)
        self.force = ti.Vector.field(2, real, vc)
        self.x_old = ti.Vector.field(2, real, vc)    # predictor–corrector: x at step start
        self.force2 = ti.Vector.field(2, real, vc)   # predictor–corrector: force at x*
        # vertex topology
        self.v_out = ti.field(ti.i32, (vc, MAX_DEGREE))
        self.v_pull = ti.field(ti.i32, vc)
        self.v_bnd = ti.field(ti.i32, vc)
        self.v_deg = ti.field(ti.i32, vc)
        self.v_touched = ti.field(ti.i64, vc)
        self.v_short = ti.field(ti.i64, vc)  # last step a short junction ended at it (4-fold)
        # junction state
        self.l0 = ti.field(real, ec)
        self.l0_bak = ti.field(real, ec)
        self.myo = ti.field(real, 2 * ec)
        self.myo_bak = ti.field(real, 2 * ec)
        self.length = ti.field(real, ec)
        self.tension = ti.field(real, ec)
        # predictor–corrector (physics.correct_junction): l0, myosin, each side's frozen pool
        # a_n, F(T_n) and the noise variates of the step start
        self.l0_old = ti.field(real, ec)
        self.myo_old = ti.field(real, 2 * ec)
        self.pool0 = ti.field(real, 2 * ec)
        self.unb0 = ti.field(real, ec)
        self.xi = ti.field(real, 2 * ec)
        # junction topology
        self.he_org = ti.field(ti.i32, 2 * ec)
        self.he_face = ti.field(ti.i32, 2 * ec)
        # cells
        self.c_he = ti.field(ti.i32, (cc, self.maxs))
        self.c_ns = ti.field(ti.i32, cc)
        self.c_kappa = ti.field(real, cc)
        self.c_gamma = ti.field(real, cc)
        self.c_A0 = ti.field(real, cc)
        self.c_P0 = ti.field(real, cc)
        self.c_beta = ti.field(real, cc)
        self.c_area = ti.field(real, cc)
        self.c_perim = ti.field(real, cc)
        self.c_mact = ti.field(real, cc)
        self.c_press = ti.field(real, cc)  # κ (A − A0), with the geometry
        self.c_ptens = ti.field(real, cc)  # Γ (P − P0)
        # a pinched corner of the cell (mesh.rules.pinched_corners): the shorter side's
        # half-edge and its far end, −1 if none
        self.c_pinch = ti.field(ti.i32, cc)
        self.c_pinch_far = ti.field(ti.i32, cc)
        self.e_keep = ti.field(ti.i32, ec)
        # the outline's sides next to a boundary junction (physics.outline_links), per batch
        self.e_onext = ti.field(ti.i32, ec)
        self.e_oprev = ti.field(ti.i32, ec)
        self.c_touched = ti.field(ti.i64, cc)  # last step a device collapse/split changed it
        # ensembles packed in one mesh: each cell's copy, each copy's first cell and seed
        self.c_copy = ti.field(ti.i32, cc)
        self.copy_off = ti.field(ti.i32, cc)
        self.copy_seed = ti.field(ti.i32, cc)
        self.copy_hstep = ti.field(ti.u32, cc)  # this step's noise-key part (rng.start_step)
        # four-fold vertices
        self.ff_v = ti.field(ti.i32, fc)
        self.ff_cells = ti.field(ti.i32, (fc, 2))
        self.ff_myo = ti.field(real, (fc, 2))
        self.ff_l0 = ti.field(real, fc)
        self.ff_born = ti.field(ti.i64, fc)
        self.ff_pair = ti.field(ti.i32, fc)
        self.ff_dir = ti.Vector.field(2, real, fc)
        self.ff_growth = ti.field(real, fc)
        # device-side collapses and backward splits (t1taichi.engine.flicker)
        self.e_park = ti.field(ti.i64, ec)
        self.park_row = ti.field(ti.i32, (ec, MAX_DEGREE))
        self.park_angle = ti.field(real, ec)
        self.park_cand = ti.field(ti.i64, ec)
        self.park_pair = ti.field(ti.i32, ec)
        self.park_dir = ti.Vector.field(2, real, ec)
        # marks per block of MARK_BLOCK junctions or cells: the loops of flicker's rare work
        # visit the marked blocks only (engine.flicker "Blocks")
        eb, cb = blocks(ec), blocks(cc)
        self.blk_cand = ti.field(ti.i64, eb)    # last step a junction in it became a candidate
        self.blk_unpark = ti.field(ti.i64, eb)  # last step one of its junctions was due back
        self.blk_parked = ti.field(ti.i32, eb)  # its parked junctions
        self.blk_touched = ti.field(ti.i64, cb)  # last step one of its cells was touched
        self.ev_int = ti.field(ti.i32, (EVENT_CAPACITY, EV_INTS))
        self.ev_step = ti.field(ti.i64, EVENT_CAPACITY)
        self.ev_angle = ti.field(real, (EVENT_CAPACITY, 2))
        # frames a batch of the serial engine recorded (steppers.ring_frame), read by the host
        # after it (read_ring): at most RING_SLOTS, and as many as RING_MAX_FLOATS hold
        self.ring = ti.field(real, min(RING_MAX_FLOATS, RING_SLOTS * ring_stride(vc, ec)))
        self.ring_step = ti.field(ti.i64, RING_SLOTS)
        # control and parameters
        self.ctrl = ti.field(ti.i32, N_CTRL)
        self.ctrl64 = ti.field(ti.i64, N_CTRL64)
        self.par = ti.field(real, N_PAR)
        self.ipar = ti.field(ti.i32, N_IPAR)
        self.lvl = ti.field(real, (MAX_LEVELS + 1, 3))  # dt, decays of each adaptive level
        self.lvl_count = ti.field(ti.i64, MAX_LEVELS + 1)  # adaptive steps made per level
        # ziggurat tables of the noise generator
        self.zig_k = ti.field(ti.i64, 128)
        self.zig_w = ti.field(ti.f64, 128)
        self.zig_f = ti.field(ti.f64, 128)
        k, w, f = rng.ziggurat_tables()
        self.zig_k.from_numpy(k)
        self.zig_w.from_numpy(w)
        self.zig_f.from_numpy(f)

    # --- counts ---------------------------------------------------------------------------
    def counts(self) -> tuple[int, int, int, int]:
        """Live ``(n_vertices, n_edges, n_cells, n_fourfold)``."""
        c = self.ctrl.to_numpy()
        return int(c[N_V]), int(c[N_E]), int(c[N_C]), int(c[N_FF])

    def read_dynamic(self, n_vertices: int, n_edges: int, n_fourfold: int,
                     pack=None) -> dict:
        """The dynamic state as numpy arrays, copied in one kernel launch.

        Parameters
        ----------
        n_vertices, n_edges, n_fourfold : int
            The live counts (those of the host mirror, equal to ``ctrl``'s).
        pack : callable, optional
            ``pack(out, nv, ne, nk)``, a kernel that fills ``out`` with
            :func:`pack_dynamic_func` (after other work of its own); default: the copy alone.

        Returns
        -------
        dict
            ``x`` (V, 2), ``l0`` (E,), ``myosin`` (2E,), ``length`` (E,) and ``tension`` (E,)
            from the last tension evaluation, and the four-fold decisions of the last test,
            ``ff_pair`` (K,) int32 (−1: stays four-fold) and ``ff_dir`` (K, 2); floats in the
            device's precision (as ``to_numpy`` gives them).
        """
        nv, ne, nk = int(n_vertices), int(n_edges), int(n_fourfold)
        out = np.empty(2 * nv + 5 * ne + 3 * nk, np.float64)
        if pack is None:
            _pack_dynamic(self, out, nv, ne, nk)
        else:
            pack(out, nv, ne, nk)
        real = out if self.real_dtype == np.float64 else out.astype(self.real_dtype)
        e0 = 2 * nv
        k0 = e0 + 5 * ne
        return {"x": real[:e0].reshape(nv, 2), "l0": real[e0: e0 + ne],
                "myosin": real[e0 + ne: e0 + 3 * ne], "length": real[e0 + 3 * ne: e0 + 4 * ne],
                "tension": real[e0 + 4 * ne: k0],
                "ff_pair": out[k0: k0 + nk].astype(np.int32),
                "ff_dir": real[k0 + nk:].reshape(nk, 2)}

    def read_for_pass(self, x: np.ndarray, l0: np.ndarray, myosin: np.ndarray,
                      n_fourfold: int, collapses: bool) -> dict:
        """What a T1 pass needs, in one kernel launch: x, l0 and myosin copied straight into
        the host mirror's arrays (no intermediate copy), the junctions due for collapse
        (a compact list, not the (E,) lengths) and the four-fold decisions.

        Parameters
        ----------
        x : (V, 2) float64, l0 : (E,) float64, myosin : (2E,) float64
            The host mirror's arrays, overwritten (C-contiguous; V and E the live counts).
        n_fourfold : int
        collapses : bool
            Whether to list the junctions due (shorter than l_T1, or a pinched corner's side
            with an end to keep): a pass with collapses.

        Returns
        -------
        dict
            ``due`` (n,) int64 junctions, ascending; ``due_length`` (n,) their lengths (the
            device's precision); ``keep`` (n,) int64 the end a collapse keeps (a pinched
            corner's side not shorter than l_T1) or −1; ``ff_pair`` (K,) int32, ``ff_dir``
            (K, 2).
        """
        nv, ne, nk = len(x), len(l0), int(n_fourfold)
        cap = 64
        while True:
            small = np.zeros(1 + 3 * nk + 3 * cap, np.float64)
            _read_for_pass(self, x, l0, myosin, small, nv, ne, nk, cap, int(collapses),
                           self.serial_copies)
            n = int(small[0])
            if n <= cap:
                break
            cap = n  # more junctions due than the list holds: again, with room for them
        rows = small[1 + 3 * nk: 1 + 3 * nk + 3 * n].reshape(n, 3)
        order = np.argsort(rows[:, 0], kind="stable")  # the atomic appends' order varies
        rows = rows[order]
        return {"due": rows[:, 0].astype(np.int64),
                "due_length": rows[:, 1].astype(self.real_dtype),
                "keep": rows[:, 2].astype(np.int64),
                "ff_pair": small[1: 1 + nk].astype(np.int32),
                "ff_dir": small[1 + nk: 1 + 3 * nk].reshape(nk, 2).astype(self.real_dtype)}

    def read_ring(self, n: int, n_vertices: int, n_edges: int) -> list[tuple[int, dict]]:
        """The ``n`` frames of the last batch's frame ring, in one launch.

        Returns
        -------
        list of (step, dict)
            Each frame's step and its ``x`` (V, 2), ``l0`` (E,), ``myosin`` (E, 2) and
            ``tension`` (E,), float64 (views of one array read from the device).
        """
        nv, ne, n = int(n_vertices), int(n_edges), int(n)
        stride = ring_stride(nv, ne)
        out = np.empty(RING_SLOTS + n * stride, np.float64)
        if n:
            _pack_ring(self, out, n, stride)
        frames = []
        for i in range(n):
            a = out[RING_SLOTS + i * stride: RING_SLOTS + (i + 1) * stride]
            e0 = 2 * nv
            frames.append((int(out[i]), {
                "x": a[:e0].reshape(nv, 2), "l0": a[e0: e0 + ne],
                "myosin": a[e0 + ne: e0 + 3 * ne].reshape(ne, 2),
                "tension": a[e0 + 3 * ne:]}))
        return frames

    def read_events(self, n: int) -> dict:
        """The first n records of the device event buffer: ``step`` (n,), ``ints`` (n, 6)
        (kind, vertex, four cells), ``angles`` (n, 2) (lost, new junction), one launch."""
        n = int(n)
        ints = np.empty((n, EV_INTS + 1), np.int64)
        reals = np.empty((n, 2), np.float64)
        if n:
            _pack_events(self, ints, reals, n)
        return {"step": ints[:, EV_INTS], "ints": ints[:, :EV_INTS], "angles": reals}

    def read_parked(self) -> np.ndarray:
        """The junctions a device collapse holds, by junction: (n,) structured ``junction``,
        ``step`` (of the collapse), ``angle`` (orientation before it, rad) and ``pair`` (the
        last four-fold test's decision: −1 stays, −2 forward, 0/1 a backward split due)."""
        ne, cap = int(self.ctrl[N_E]), max(int(self.ctrl[N_PARK]), 1)
        while True:  # one launch, not three whole fields to numpy
            ints = np.zeros((cap + 1, 3), np.int64)  # row 0: the count; (junction, step, pair)
            angle = np.zeros(cap, np.float64)
            _read_parked(self, ints, angle, ne, cap, self.serial_copies)
            n = int(ints[0, 0])
            if n <= cap:
                break
            cap = n
        order = np.argsort(ints[1:n + 1, 0], kind="stable")  # the atomic appends' order varies
        rows = ints[1:n + 1][order]
        out = np.zeros(n, [("junction", np.int64), ("step", np.int64),
                           ("angle", np.float64), ("pair", np.int32)])
        out["junction"], out["step"], out["pair"] = rows[:, 0], rows[:, 1], rows[:, 2]
        out["angle"] = angle[:n][order]
        return out

    def nbytes(self) -> int:
        """Device memory held by all fields (bytes)."""
        total = 0
        for value in vars(self).values():
            if isinstance(value, ti.Field):
                comps = value.n * value.m if isinstance(value, ti.MatrixField) else 1
                size = 8 if value.dtype in (ti.f64, ti.i64, ti.u64) else 4
                total += int(np.prod(value.shape)) * comps * size
        return total


@ti.kernel
def _pack_dynamic(s: ti.template(), out: ti.types.ndarray(), nv: ti.i32, ne: ti.i32,
                  nk: ti.i32):
    pack_dynamic_func(s, out, nv, ne, nk)


@ti.func
def pack_dynamic_func(s: ti.template(), out: ti.template(), nv: ti.i32, ne: ti.i32,
                      nk: ti.i32):
    """x, l0, myosin, lengths, tensions, four-fold pairings and directions into one flat f64
    array (the layout :meth:`DeviceState.read_dynamic` unpacks)."""
    ti.loop_config(serialize=s.serial_copies)
    for v in range(nv):
        for j in ti.static(range(2)):
            out[2 * v + j] = s.x[v][j]
    ti.loop_config(serialize=s.serial_copies)
    for e in range(ne):
        e0 = 2 * nv
        out[e0 + e] = s.l0[e]
        for j in ti.static(range(2)):
            out[e0 + ne + 2 * e + j] = s.myo[2 * e + j]
        out[e0 + 3 * ne + e] = s.length[e]
        out[e0 + 4 * ne + e] = s.tension[e]
    ti.loop_config(serialize=s.serial_copies)
    for i in range(nk):
        k0 = 2 * nv + 5 * ne
        out[k0 + i] = ti.cast(s.ff_pair[i], ti.f64)
        for j in ti.static(range(2)):
            out[k0 + nk + 2 * i + j] = s.ff_dir[i][j]


@ti.kernel
def _read_for_pass(s: ti.template(), x: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   l0: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   myo: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   small: ti.types.ndarray(dtype=ti.f64, ndim=1), nv: ti.i32, ne: ti.i32,
                   nk: ti.i32, cap: ti.i32, collapses: ti.i32, serial: ti.template()):
    """:meth:`DeviceState.read_for_pass`: ``small`` (zeroed) gets the number due, the
    four-fold pairings and directions, then (junction, length, end kept) per junction due
    (the first ``cap``, in the order the loop's atomic appends give).  ``serial``: the
    state's ``serial_copies``, passed so that it is part of the compiled kernel's key."""
    ti.loop_config(serialize=serial)
    for v in range(nv):
        for j in ti.static(range(2)):
            x[v, j] = s.x[v][j]
    ti.loop_config(serialize=serial)
    for i in range(nk):
        small[1 + i] = ti.cast(s.ff_pair[i], ti.f64)
        for j in ti.static(range(2)):
            small[1 + nk + 2 * i + j] = s.ff_dir[i][j]
    base = 1 + 3 * nk
    ti.loop_config(serialize=serial)
    for e in range(ne):
        l0[e] = s.l0[e]
        for j in ti.static(range(2)):
            myo[2 * e + j] = s.myo[2 * e + j]
        if collapses:
            short = s.length[e] < s.par[P_LT1]
            if short or s.e_keep[e] >= 0:
                k = ti.cast(ti.atomic_add(small[0], 1.0), ti.i32)
                if k < cap:
                    small[base + 3 * k] = ti.cast(e, ti.f64)
                    small[base + 3 * k + 1] = ti.cast(s.length[e], ti.f64)
                    small[base + 3 * k + 2] = -1.0 if short else ti.cast(s.e_keep[e], ti.f64)


@ti.kernel
def _read_parked(s: ti.template(), ints: ti.types.ndarray(dtype=ti.i64, ndim=2),
                 angle: ti.types.ndarray(dtype=ti.f64, ndim=1), ne: ti.i32, cap: ti.i32,
                 serial: ti.template()):
    """:meth:`DeviceState.read_parked`: ``ints[0, 0]`` (zeroed) the number parked, then per
    parked junction (the first ``cap``) ``ints`` (junction, step, pair) and its angle."""
    ti.loop_config(serialize=serial)
    for e in range(ne):
        if s.e_park[e] >= 0:
            k = ti.atomic_add(ints[0, 0], 1)
            if k < cap:
                ints[k + 1, 0] = e
                ints[k + 1, 1] = s.e_park[e]
                ints[k + 1, 2] = s.park_pair[e]
                angle[k] = ti.cast(s.park_angle[e], ti.f64)


@ti.kernel
def _pack_ring(s: ti.template(), out: ti.types.ndarray(), n: ti.i32, stride: ti.i32):
    ti.loop_config(serialize=s.serial_copies)
    for i in range(n):
        out[i] = ti.cast(s.ring_step[i], ti.f64)
    ti.loop_config(serialize=s.serial_copies)
    for k in range(n * stride):
        out[RING_SLOTS + k] = s.ring[k]


@ti.kernel
def _pack_events(s: ti.template(), ints: ti.types.ndarray(), reals: ti.types.ndarray(),
                 n: ti.i32):
    ti.loop_config(serialize=s.serial_copies)
    for i in range(n):
        for j in ti.static(range(EV_INTS)):
            ints[i, j] = s.ev_int[i, j]
        ints[i, EV_INTS] = s.ev_step[i]
        for j in ti.static(range(2)):
            reals[i, j] = s.ev_angle[i, j]


#: Smallest capacity (vertices, junctions, cells) of a pooled device state: every kernel compiles
#: once per state object, and a few thousand rows cost nothing per step (the loops run over the
#: live counts).  Side capacities are rounded up to a multiple of 8 for the same reason.
MIN_CAPACITY = 1 << 11
#: Smallest four-fold capacity of a pooled state, for the same reason (a state of
#: :data:`MIN_CAPACITY` junctions asks for at most ``2048 // 16`` records).
MIN_FF_CAPACITY = 1 << 7


class StatePool:
    """Reuses device states between simulations of one process.

    Taichi compiles a kernel once per distinct state object passed as ``ti.template()``, so a
    fresh state per simulation would recompile every kernel (seconds) for every run of a sweep
    or a test.  The pool hands out a free state whose capacities suffice (capacities are
    rounded up to powers of two, so nearby sizes share one) and takes it back when its
    simulation is garbage-collected or closed.  Capacities start at :data:`MIN_CAPACITY`, so
    that all small meshes (the hexagonal scenes, test meshes) share one size class, and the
    four-fold capacity at :data:`MIN_FF_CAPACITY`.  Of the free states that fit it hands out
    the smallest, then the oldest, so that one state collects the kernels of every feature
    set a process runs; the others serve simulations that live at the same time.
    """

    def __init__(self):
        self._free: list[DeviceState] = []
        self._made: list[DeviceState] = []   # every state of the pool, oldest first

    def _rank(self, state: DeviceState) -> tuple[int, int]:
        return state.vcap, self._made.index(state)

    @staticmethod
    def _round(n: int) -> int:
        return max(MIN_CAPACITY, 1 << int(n - 1).bit_length())

    def acquire(self, n_vertices, n_edges, n_cells, max_sides, ff_capacity) -> DeviceState:
        """A free state with at least these capacities (a new one if none fits).

        Before making a new state it collects garbage once: a simulation that was dropped but
        sits in a reference cycle still holds its state until the collector runs, and a
        collection (milliseconds) costs far less than compiling every kernel for a new state.
        """
        def free_fit():
            fits = [st for st in self._free
                    if st.vcap >= n_vertices and st.ecap >= n_edges and st.ccap >= n_cells
                    and st.maxs >= max_sides and st.ffcap >= ff_capacity
                    and st.vcap <= 4 * self._round(n_vertices)]
            # the smallest, then the oldest: kernels compiled for one simulation's features
            # are there for the next one with the same (a state two simulations never shared
            # is used only while both live)
            return min(fits, key=self._rank) if fits else None

        st = free_fit()
        if st is None:
            gc.collect()  # runs the finalizers of dropped simulations (DeviceTissue.allocate)
            st = free_fit()
        if st is not None:
            self._free.remove(st)
            return st
        st = DeviceState(self._round(n_vertices), self._round(n_edges), self._round(n_cells),
                         -(-max_sides // 8) * 8,
                         max(MIN_FF_CAPACITY, 1 << int(ff_capacity - 1).bit_length()))
        self._made.append(st)
        return st

    def release(self, state: DeviceState) -> None:
        """Return a state to the pool."""
        if state not in self._free:
            self._free.append(state)


#: The process-wide pool (one Taichi runtime per process).
POOL = StatePool()
