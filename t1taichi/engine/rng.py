"""Counter-based Gaussian noise keyed by (seed, step, cell pair) (SPEC §7).

A noise value is a pure function of its key, so runs are bit-reproducible on any thread count
and backend, are unaffected by re-indexing vertices or junctions after T1s, and a path can be
refined: with ``noise_substeps = r`` a step's Brownian increment is the sum of ``r`` increments
of the fine grid ``dt / r`` (fine index ``step * r + j``), so halving ``dt`` while doubling
``r`` gives the same Brownian path.

The hash is the MurmurHash3 32-bit finaliser chained over the key words; two 32-bit outputs
give two uniforms in (0, 1] and a Box–Muller pair.  The same functions exist in numpy
(:func:`normal_pair_np`) for the reference implementation and tests.
"""


import math

import numpy as np
import taichi as ti

_C1, _C2, _GOLD = 0x85EBCA6B, 0xC2B2AE35, 0x9E3779B9
_INV32 = 1.0 / 4294967296.0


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
def key_hash(seed: ti.i32, fine_step: ti.i64, c_lo: ti.i32, c_hi: ti.i32) -> ti.u32:
    """Hash of (seed, fine step, cell pair) with ``c_lo < c_hi`` (−1 is the outside)."""
    lo = ti.cast(fine_step & ti.i64(0xFFFFFFFF), ti.u32)
    hi = ti.cast((fine_step >> 32) & ti.i64(0xFFFFFFFF), ti.u32)
    h = fmix32(ti.cast(seed, ti.u32) * ti.u32(_GOLD) + lo)
    h = fmix32(h ^ (hi * ti.u32(_C2) + ti.u32(0x27D4EB2F)))
    h = fmix32(h ^ ti.cast(c_lo + 1, ti.u32) * ti.u32(_C1))
    h = fmix32(h ^ ti.cast(c_hi + 1, ti.u32) * ti.u32(_GOLD))
    return h


@ti.func
def normal_pair(seed: ti.i32, fine_step: ti.i64, c_lo: ti.i32, c_hi: ti.i32):
    """Two independent standard normals for the two sides of the junction between cells
    ``c_lo < c_hi`` (first for ``c_lo``'s side, second for ``c_hi``'s)."""
    h = key_hash(seed, fine_step, c_lo, c_hi)
    u1 = (ti.cast(fmix32(h ^ ti.u32(0x68E31DA4)), ti.f64) + 1.0) * _INV32
    u2 = ti.cast(fmix32(h ^ ti.u32(0xB5297A4D)), ti.f64) * _INV32
    r = ti.sqrt(-2.0 * ti.log(u1))
    ang = 2.0 * math.pi * u2
    return r * ti.cos(ang), r * ti.sin(ang)


# --- numpy twins (reference implementation, tests) -------------------------------------------
def _fmix32_np(h):
    h = h.astype(np.uint64) & 0xFFFFFFFF
    h ^= h >> 16
    h = (h * _C1) & 0xFFFFFFFF
    h ^= h >> 13
    h = (h * _C2) & 0xFFFFFFFF
    h ^= h >> 16
    return h


def normal_pair_np(seed, fine_step, c_lo, c_hi):
    """numpy version of :func:`normal_pair` (vectorised over ``c_lo``, ``c_hi``)."""
    c_lo = np.asarray(c_lo, np.int64)
    c_hi = np.asarray(c_hi, np.int64)
    m = 0xFFFFFFFF
    fine_step = int(fine_step)
    lo, hi = fine_step & m, (fine_step >> 32) & m
    h = _fmix32_np(np.full(c_lo.shape, (seed * _GOLD + lo) & m, np.uint64))
    h = _fmix32_np(h ^ np.uint64((hi * _C2 + 0x27D4EB2F) & m))
    h = _fmix32_np(h ^ ((c_lo + 1).astype(np.uint64) * _C1 & m))
    h = _fmix32_np(h ^ ((c_hi + 1).astype(np.uint64) * _GOLD & m))
    u1 = (_fmix32_np(h ^ np.uint64(0x68E31DA4)).astype(np.float64) + 1.0) * _INV32
    u2 = _fmix32_np(h ^ np.uint64(0xB5297A4D)).astype(np.float64) * _INV32
    r = np.sqrt(-2.0 * np.log(u1))
    ang = 2.0 * math.pi * u2
    return r * np.cos(ang), r * np.sin(ang)
