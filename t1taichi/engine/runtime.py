"""One Taichi runtime per process: initialisation, arch selection, precision.

Taichi can be initialised only once per process without invalidating every field
(TAICHI_NOTES), so :func:`init` is idempotent: a second call with the same settings is free,
one with different settings raises an error that says how to proceed.
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass

import taichi as ti

__all__ = ["init", "current", "real", "available_archs", "RuntimeInfo"]


@dataclass(frozen=True)
class RuntimeInfo:
    """The settings the process's Taichi runtime was initialised with."""

    arch: str          # "cpu" or "gpu" (the arch actually obtained)
    backend: str       # Taichi's name, e.g. "x64", "cuda", "vulkan"
    precision: str     # "f64" or "f32"
    threads: int | None


_CURRENT: RuntimeInfo | None = None


def init(arch: str = "auto", precision: str = "f64", threads: int | None = None,
         quiet: bool = True) -> RuntimeInfo:
    """Initialise Taichi once for this process and return what was obtained.

    Parameters
    ----------
    arch : {"auto", "cpu", "gpu"}
        "gpu" is CUDA (the model needs f64; Vulkan would be Mesa's CPU emulation on a
        machine without a GPU); "auto" takes CUDA where it exists, else the CPU; "cpu" is
        the LLVM CPU backend.
    precision : {"f64", "f32"}
        Default floating-point type of fields and kernels.
    threads : int, optional
        Number of CPU threads (``cpu_max_num_threads``).
    quiet : bool
        Lower Taichi's log level to warnings.

    Raises
    ------
    RuntimeError
        If Taichi was already initialised here with other settings, or ``arch="gpu"`` was
        asked for and no GPU backend exists.
    """
    global _CURRENT
    if arch not in ("auto", "cpu", "gpu"):
        raise ValueError(f"arch = {arch!r} is not accepted: expected 'auto', 'cpu' or 'gpu'")
    if precision not in ("f64", "f32"):
        raise ValueError(f"precision = {precision!r} is not accepted: expected 'f64' or 'f32'")
    if _CURRENT is not None:
        same = (precision == _CURRENT.precision and threads in (None, _CURRENT.threads)
                and arch in ("auto", _CURRENT.arch))
        if not same:
            raise RuntimeError(
                f"Taichi is already initialised in this process with arch={_CURRENT.arch}, "
                f"precision={_CURRENT.precision}, threads={_CURRENT.threads}; asked for "
                f"arch={arch}, precision={precision}, threads={threads}. Use one setting per "
                "process (start a new process for another arch or precision).")
        return _CURRENT
    kwargs = {
        "default_fp": ti.f64 if precision == "f64" else ti.f32,
        "default_ip": ti.i32,
        # Bit-reproducibility: no reassociation, so both step engines and any thread count
        # give identical numbers on the CPU.
        "fast_math": False,
        "log_level": ti.WARN if quiet else ti.INFO,
    }
    if threads is not None:
        kwargs["cpu_max_num_threads"] = int(threads)
    if fast_compile():
        kwargs["advanced_optimization"] = False
    if debug():
        kwargs.update(debug=True, check_out_of_bound=True)
    has_cuda = _supported("cuda")
    if arch == "gpu" and not has_cuda:
        raise RuntimeError("arch='gpu' was asked for but Taichi finds no CUDA GPU here; use "
                           "arch='cpu' or 'auto'")
    # ti.init prints "[Taichi] Starting on arch=..." to stdout, which would corrupt the
    # machine-readable output of `t1taichi ... --json`: send it to stderr
    with contextlib.redirect_stdout(sys.stderr):
        ti.init(arch=ti.cuda if arch != "cpu" and has_cuda else ti.cpu, **kwargs)
    backend = ti.lang.impl.current_cfg().arch.name
    got = "cpu" if backend in ("x64", "arm64") else "gpu"
    _CURRENT = RuntimeInfo(arch=got, backend=backend, precision=precision, threads=threads)
    return _CURRENT


def fast_compile() -> bool:
    """Whether ``T1TAICHI_FAST_COMPILE`` asks for Taichi's quick compilation.

    Set (to anything but ``0``), :func:`init` turns Taichi's own IR optimisation off
    (``advanced_optimization=False``): the step kernel compiles ≈ 4× faster (≈ 6 s instead of
    ≈ 23 s on the 2-core development machine, where a cold start compiles one per phase and
    feature set) and steps ≈ 13 % slower, with the same numbers (fast_math stays off).  The
    test suite sets it; long runs and sweeps are better without it.
    """
    return os.environ.get("T1TAICHI_FAST_COMPILE", "0") not in ("", "0")


def debug() -> bool:
    """Whether ``T1TAICHI_DEBUG`` asks for Taichi's debug mode (set, to anything but ``0``):
    every field access in the kernels is checked against the field's bounds and a kernel
    stops with the field and index at the first one outside, several times slower.  Taichi
    does not check bounds otherwise, so a write past a field's end can go unnoticed; run the
    tests with it after changing how the device state is sized or indexed."""
    return os.environ.get("T1TAICHI_DEBUG", "0") not in ("", "0")


def current() -> RuntimeInfo | None:
    """The runtime settings, or None before :func:`init`."""
    return _CURRENT


def real():
    """The Taichi float type of the runtime (``ti.f64`` or ``ti.f32``)."""
    if _CURRENT is None:
        raise RuntimeError("t1taichi.engine.runtime.init() has not been called")
    return ti.f64 if _CURRENT.precision == "f64" else ti.f32


def _supported(name: str) -> bool:
    arch = getattr(ti, name, None)
    if arch is None:
        return False
    try:
        return bool(ti.lang.misc.is_arch_supported(arch))
    except Exception:  # probing a backend may fail in many driver-specific ways
        return False


def available_archs() -> list[str]:
    """Taichi compute backends usable on this machine (probed without ``ti.init``).

    OpenGL is not probed: Taichi 1.7.4's OpenGL probe crashes the process on machines with
    Mesa but no display.
    """
    return [name for name in ("x64", "arm64", "cuda", "vulkan", "metal") if _supported(name)]
