"""Counter-based Gaussian noise keyed by (seed, step, cell pair) (SPEC §7).

A noise value is a pure function of its key, so runs are bit-reproducible on any thread count
and backend, are unaffected by re-indexing vertices or junctions after T1s, and a path can be
refined: with ``noise_substeps = r`` a step's Brownian increment is the sum of ``r`` increments
of the fine grid ``dt / r`` (fine index ``step * r + j``), so halving ``dt`` while doubling
``r`` gives the same Brownian path.

The key hash is the MurmurHash3 32-bit finaliser chained over the key words, (seed, step)
first: that half is the same for every junction of a copy, and a fixed step computes it once
per copy (:func:`start_step`) before the junctions add their cell pair.  Each side of a
junction then draws from its own counter stream ``w_j = fmix32(h_side + j·φ)``, j = 0, 1, …,
through the ziggurat method of Marsaglia & Tsang (2000, 128 layers): 97.5 % of draws cost one
hash, one table look-up, one comparison and one multiplication; the rest take the exact
rejection path.  (Box–Muller with libm's transcendentals cost ~60 ns a pair here; the ziggurat
~5 ns a draw.)  The numpy twin (:func:`normal_pair_np`) gives the same numbers.

An adaptive step (:mod:`t1taichi.engine.adaptive`) of any dyadic length draws its increments
from a tree instead (:func:`tree_pair`, Lévy's midpoint construction), whose top is the draw of
the fixed-step run at dt: every sequence of step lengths samples that one Brownian path.
"""

import math

import numpy as np
import taichi as ti

_C1, _C2, _GOLD = 0x85EBCA6B, 0xC2B2AE35, 0x9E3779B9
_SIDE_LO, _SIDE_HI = 0x68E31DA4, 0xB5297A4D
_ZIG_R = 3.442619855899
_ZIG_V = 9.91256303526217e-3
_INV32 = 1.0 / 4294967296.0
#: Rejection rounds after which a draw gives up and returns its last candidate (never reached
#: in practice: each round is accepted with probability > 0.97).
_MAX_ROUNDS = 64


def ziggurat_tables():
    """The 128-layer ziggurat tables (k: u32 thresholds as int64, w, f) as numpy arrays."""
    m1 = 2147483648.0
    k = np.zeros(128, np.int64)
    w = np.zeros(128)
    f = np.zeros(128)
    dn = tn = _ZIG_R
    q = _ZIG_V / math.exp(-0.5 * dn * dn)
    k[0] = int((dn / q) * m1)
    k[1] = 0
    w[0] = q / m1
    w[127] = dn / m1
    f[0] = 1.0
    f[127] = math.exp(-0.5 * dn * dn)
    for i in range(126, 0, -1):
        dn = math.sqrt(-2.0 * math.log(_ZIG_V / dn + math.exp(-0.5 * dn * dn)))
        k[i + 1] = int((dn / tn) * m1)
        tn = dn
        f[i] = math.exp(-0.5 * dn * dn)
        w[i] = dn / m1
    return k, w, f


@ti.func
def fmix32(h: ti.u32) -> ti.u32:
    """MurmurHash3 finaliser: a bijective avalanche mix of 32 bits."""
    h ^= h >> ti.u32(16)
    h *= ti.u32(_C1)
    h ^= h >> ti.u32(13)
    h *= ti.u32(_C2)
    h ^= h >> ti.u32(16)
    return h


@ti.func
def step_hash(seed: ti.i32, fine_step: ti.i64) -> ti.u32:
    """The part of :func:`key_hash` that depends on (seed, fine step) only: one value per
    ensemble copy and step (``copy_hstep``, :func:`start_step`), shared by all its junctions."""
    lo = ti.cast(fine_step & ti.i64(0xFFFFFFFF), ti.u32)
    hi = ti.cast((fine_step >> 32) & ti.i64(0xFFFFFFFF), ti.u32)
    h = fmix32(ti.cast(seed, ti.u32) * ti.u32(_GOLD) + lo)
    return fmix32(h ^ (hi * ti.u32(_C2) + ti.u32(0x27D4EB2F)))


@ti.func
def pair_hash(h_step: ti.u32, c_lo: ti.i32, c_hi: ti.i32) -> ti.u32:
    """The rest of :func:`key_hash`: the cell pair ``c_lo < c_hi`` mixed into a step hash."""
    h = fmix32(h_step ^ ti.cast(c_lo + 1, ti.u32) * ti.u32(_C1))
    return fmix32(h ^ ti.cast(c_hi + 1, ti.u32) * ti.u32(_GOLD))


@ti.func
def key_hash(seed: ti.i32, fine_step: ti.i64, c_lo: ti.i32, c_hi: ti.i32) -> ti.u32:
    """Hash of (seed, fine step, cell pair) with ``c_lo < c_hi`` (−1 is the outside)."""
    return pair_hash(step_hash(seed, fine_step), c_lo, c_hi)


@ti.func
def _word(h: ti.u32, j: ti.i32) -> ti.u32:
    """Word j of the counter stream of h."""
    return fmix32(h + ti.cast(j, ti.u32) * ti.u32(_GOLD))


@ti.func
def _uniform(h: ti.u32, j: ti.i32) -> ti.f64:
    """A uniform in (0, 1] from word j."""
    return (ti.cast(_word(h, j), ti.f64) + 1.0) * _INV32


@ti.func
def ziggurat(s: ti.template(), h: ti.u32) -> ti.f64:
    """A standard normal from the counter stream of h (tables in ``s.zig_*``)."""
    j = 0
    hz = ti.cast(_word(h, j), ti.i32)
    j += 1
    iz = hz & 127
    x = hz * s.zig_w[iz]
    if ti.abs(ti.cast(hz, ti.i64)) >= s.zig_k[iz]:
        done = 0
        rounds = 0
        while done == 0 and rounds < _MAX_ROUNDS:
            rounds += 1
            x = hz * s.zig_w[iz]
            if iz == 0:  # the tail beyond r
                t = 0.0
                while rounds < _MAX_ROUNDS:
                    rounds += 1
                    t = -ti.log(_uniform(h, j)) / _ZIG_R
                    y = -ti.log(_uniform(h, j + 1))
                    j += 2
                    if y + y >= t * t:
                        break
                x = _ZIG_R + t
                if hz <= 0:
                    x = -x
                done = 1
            else:
                u = _uniform(h, j)
                j += 1
                if s.zig_f[iz] + u * (s.zig_f[iz - 1] - s.zig_f[iz]) < ti.exp(-0.5 * x * x):
                    done = 1
                else:
                    hz = ti.cast(_word(h, j), ti.i32)
                    j += 1
                    iz = hz & 127
                    x = hz * s.zig_w[iz]
                    if ti.abs(ti.cast(hz, ti.i64)) < s.zig_k[iz]:
                        done = 1
    return x


@ti.func
def normal_pair(s: ti.template(), seed: ti.i32, fine_step: ti.i64, c_lo: ti.i32,
                c_hi: ti.i32):
    """Two independent standard normals for the two sides of the junction between cells
    ``c_lo < c_hi`` (first for ``c_lo``'s side, second for ``c_hi``'s)."""
    return hashed_pair(s, key_hash(seed, fine_step, c_lo, c_hi))


@ti.func
def hashed_pair(s: ti.template(), h: ti.u32):
    """:func:`normal_pair` from its key hash."""
    return ziggurat(s, fmix32(h ^ ti.u32(_SIDE_LO))), ziggurat(s, fmix32(h ^ ti.u32(_SIDE_HI)))


@ti.func
def pair_key(s: ti.template(), e: ti.i32, packed: ti.template()):
    """The noise key of junction e: its ensemble copy and its cell pair ``lo < hi`` in the
    ids local to that copy (so a copy packed with others draws exactly the numbers of a lone
    run); the copy's seed is ``copy_seed[copy]``.  A lone run (``packed`` False) is copy 0
    with offset 0: its ids are the local ones."""
    c0 = s.he_face[2 * e]
    c1 = s.he_face[2 * e + 1]
    k = 0
    l0 = c0
    l1 = c1
    if ti.static(packed):
        k = s.c_copy[ti.max(c0, c1)]
        off = s.copy_off[k]
        l0 = -1
        l1 = -1
        if c0 >= 0:
            l0 = c0 - off
        if c1 >= 0:
            l1 = c1 - off
    return k, ti.min(l0, l1), ti.max(l0, l1)


@ti.func
def by_side(e_faces_swapped, z_lo, z_hi):
    """The draws for the cells ``lo``, ``hi`` in the order of the junction's sides."""
    n0 = z_lo
    n1 = z_hi
    if e_faces_swapped:
        n0 = z_hi
        n1 = z_lo
    return n0, n1


@ti.func
def start_step(s: ti.template(), step: ti.i64, n_copies: ti.i32):
    """The step part of the noise keys of copies 0..n_copies−1 at ``step`` into
    ``copy_hstep`` (what :func:`noise_pair` with one substep reads): once per step, not once
    per junction (a serial loop: a handful of copies, no thread-pool wake-up)."""
    ti.loop_config(serialize=True)
    for k in range(n_copies):
        s.copy_hstep[k] = step_hash(s.copy_seed[k], step)


@ti.func
def noise_pair(s: ti.template(), e: ti.i32, step: ti.i64, substeps: ti.template(),
               packed: ti.template()):
    """Brownian increments (per unit √(f dt)) of both sides of junction e for this step: the
    sum of ``substeps`` fine-grid increments, scaled to unit variance.  With one substep the
    key's step part comes from :func:`start_step`, which must have run for ``step``
    (``packed``: see :func:`pair_key`)."""
    k, lo, hi = pair_key(s, e, packed)
    z_lo = 0.0
    z_hi = 0.0
    if ti.static(substeps == 1):
        z_lo, z_hi = hashed_pair(s, pair_hash(s.copy_hstep[k], lo, hi))
    else:
        for j in ti.static(range(substeps)):
            a, b = normal_pair(s, s.copy_seed[k], step * substeps + j, lo, hi)
            z_lo += a
            z_hi += b
        scale = 1.0 / ti.sqrt(ti.cast(substeps, ti.f64))
        z_lo *= scale
        z_hi *= scale
    return by_side(s.he_face[2 * e] > s.he_face[2 * e + 1], z_lo, z_hi)


@ti.func
def tree_node(level: ti.i32, index: ti.i64) -> ti.i64:
    """The key of a node of the noise tree below its top: negative, so that it never meets
    the key of a top-level step (a step index ≥ 0)."""
    return -(ti.i64(level) << 48) - index - 1


@ti.func
def tree_pair(s: ti.template(), e: ti.i32, step: ti.i64, levels: ti.i32, level: ti.i32,
              packed: ti.template()):
    """Brownian increments (per unit √(f dt)) of both sides of junction e over an adaptive step
    of 2**level ticks starting at tick ``step`` (a multiple of its length), K = ``levels``.

    Lévy's midpoint construction: the top step of 2**K ticks (a step of the fixed-step run
    at dt, keyed by its index ``step >> K`` as there) draws u ~ N(0, 1); each halving splits
    the parent's increment between its halves, (u ± z)/√2 for the first and the second half,
    with z ~ N(0, 1) keyed by the parent node.  The halves' increments sum to the parent's and
    are independent N(0, 1) given nothing, so every choice of levels samples one Brownian
    path.  Costs K − level + 1 draws per side (``packed``: see :func:`pair_key`).
    """
    k, lo, hi = pair_key(s, e, packed)
    seed = s.copy_seed[k]
    z_lo, z_hi = normal_pair(s, seed, step >> levels, lo, hi)
    inv_sqrt2 = 0.7071067811865476
    j = levels - 1
    while j >= level:
        a, b = normal_pair(s, seed, tree_node(j + 1, step >> (j + 1)), lo, hi)
        sign = 1.0 - 2.0 * ti.cast((step >> j) & 1, ti.f64)
        z_lo = (z_lo + sign * a) * inv_sqrt2
        z_hi = (z_hi + sign * b) * inv_sqrt2
        j -= 1
    return by_side(s.he_face[2 * e] > s.he_face[2 * e + 1], z_lo, z_hi)


# --- numpy twins (reference implementation, tests) -------------------------------------------
_M32 = np.uint64(0xFFFFFFFF)
_TABLES = ziggurat_tables()


def _fmix32_np(h):
    h = np.asarray(h, np.uint64) & _M32
    h ^= h >> np.uint64(16)
    h = (h * np.uint64(_C1)) & _M32
    h ^= h >> np.uint64(13)
    h = (h * np.uint64(_C2)) & _M32
    h ^= h >> np.uint64(16)
    return h


def _word_np(h, j):
    return _fmix32_np((h + np.uint64(_GOLD) * np.asarray(j, np.uint64)) & _M32)


def _i32(w):
    return w.astype(np.uint32).view(np.int32).astype(np.int64)


def _uniform_np(h, j):
    return (_word_np(h, j).astype(np.float64) + 1.0) * _INV32


def _ziggurat_np(h):
    k, w, f = _TABLES
    hz = _i32(_word_np(h, 0))
    iz = hz & 127
    x = hz * w[iz]
    slow = np.flatnonzero(np.abs(hz) >= k[iz])
    for i in slow:  # 2.5 % of draws: the exact rejection path, element by element
        hi, hzi, izi, j = h[i], int(hz[i]), int(iz[i]), 1
        xi = hzi * w[izi]
        rounds = 0
        while rounds < _MAX_ROUNDS:
            rounds += 1
            xi = hzi * w[izi]
            if izi == 0:
                t = 0.0
                while rounds < _MAX_ROUNDS:
                    rounds += 1
                    t = -math.log(float(_uniform_np(hi, j))) / _ZIG_R
                    y = -math.log(float(_uniform_np(hi, j + 1)))
                    j += 2
                    if y + y >= t * t:
                        break
                xi = _ZIG_R + t
                if hzi <= 0:
                    xi = -xi
                break
            u = float(_uniform_np(hi, j))
            j += 1
            if f[izi] + u * (f[izi - 1] - f[izi]) < math.exp(-0.5 * xi * xi):
                break
            hzi = int(_i32(_word_np(hi, j)))
            j += 1
            izi = hzi & 127
            xi = hzi * w[izi]
            if abs(hzi) < k[izi]:
                break
        x[i] = xi
    return x


def normal_pair_np(seed, fine_step, c_lo, c_hi):
    """numpy version of :func:`normal_pair` (vectorised over ``c_lo``, ``c_hi``)."""
    c_lo = np.asarray(c_lo, np.int64)
    c_hi = np.asarray(c_hi, np.int64)
    m = 0xFFFFFFFF
    fine_step = int(fine_step)
    lo, hi = fine_step & m, (fine_step >> 32) & m
    h = _fmix32_np(np.full(c_lo.shape, (seed * _GOLD + lo) & m, np.uint64))
    h = _fmix32_np(h ^ np.uint64((hi * _C2 + 0x27D4EB2F) & m))
    h = _fmix32_np(h ^ (((c_lo + 1) & m).astype(np.uint64) * np.uint64(_C1) & _M32))
    h = _fmix32_np(h ^ (((c_hi + 1) & m).astype(np.uint64) * np.uint64(_GOLD) & _M32))
    return (_ziggurat_np(_fmix32_np(h ^ np.uint64(_SIDE_LO))),
            _ziggurat_np(_fmix32_np(h ^ np.uint64(_SIDE_HI))))
