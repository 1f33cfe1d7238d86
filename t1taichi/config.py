"""Frozen, validated configuration: model parameters, protocol, run options.

Every configuration object is a frozen dataclass whose fields carry their accepted range in
their metadata; ``__post_init__`` checks them all and raises :class:`ConfigError` naming the
field, the bad value and what would be accepted.  Objects round-trip through plain dicts
(``to_dict`` / ``from_dict``, written into HDF5 attributes) and load from TOML tables, where an
unknown key is an error with a "did you mean" hint.

Units throughout: length a (hexagon side), time t* = ζ/(Γ + k), force f* = (Γ + k) a
(SPEC §2); for the single junction t* = ζ/k and force k a (SPEC §1).

Examples
--------
>>> from t1taichi.config import ModelParams, Protocol
>>> p = ModelParams(beta=0.8, f_pull=0.15)
>>> round(p.k0, 4)
6.6667
>>> Protocol().t_active_for(p)
1600.0
>>> ModelParams(tau_m=-1.0)
Traceback (most recent call last):
...
t1taichi.errors.ConfigError: tau_m = -1.0 is out of range: expected a number > 0.0
"""

from __future__ import annotations

import dataclasses
import difflib
import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from t1taichi.errors import ConfigError

__all__ = [
    "ConfigError",
    "JunctionParams",
    "ModelParams",
    "Protocol",
    "RunOptions",
    "CellType",
    "CELL_TYPES",
    "PER_CELL_PARAMS",
    "load_toml",
    "check_keys",
    "Config",
    "numeric",
    "choice",
]


class CellType(enum.IntEnum):
    """The integer code of a cell's type, as stored in ``cell_type`` arrays (int8).

    By default passive cells have no active tension (``beta = 0``), buffer cells
    ``buffer_factor * beta`` and active cells ``beta`` (:meth:`ModelParams.per_type`).
    """

    PASSIVE = 0
    BUFFER = 1
    ACTIVE = 2


#: Cell type names, in the order of their integer codes (passive 0, buffer 1, active 2).
CELL_TYPES = tuple(t.name.lower() for t in CellType)
#: Parameters that may be overridden per cell type (``ModelParams.type_overrides``).
PER_CELL_PARAMS = ("kappa", "gamma", "A0", "P0", "beta")


def numeric(lo=None, hi=None, *, lo_open=False, hi_open=False, optional=False, integer=False,
         units="", doc=""):
    """Metadata for a numeric field with an accepted range."""
    return {"kind": "int" if integer else "num", "lo": lo, "hi": hi, "lo_open": lo_open,
            "hi_open": hi_open, "optional": optional, "units": units, "doc": doc}


def choice(*choices, doc=""):
    """Metadata for a field that takes one of ``choices``."""
    return {"kind": "choice", "choices": choices, "doc": doc}


def _range_text(md) -> str:
    lo, hi = md["lo"], md["hi"]
    parts = []
    if lo is not None:
        parts.append(f"{'>' if md['lo_open'] else '>='} {lo}")
    if hi is not None:
        parts.append(f"{'<' if md['hi_open'] else '<='} {hi}")
    what = "an integer" if md["kind"] == "int" else "a number"
    text = f"{what} " + " and ".join(parts) if parts else f"{what}"
    if md.get("optional"):
        text += " (or unset)"
    return text.strip()


def _coerce(name: str, value: Any, md: Mapping[str, Any]) -> Any:
    """Check one field value against its metadata; return the normalised value."""
    kind = md["kind"]
    if kind == "choice":
        if value not in md["choices"]:
            hint = difflib.get_close_matches(str(value), [str(c) for c in md["choices"]], n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise ConfigError(f"{name} = {value!r} is not accepted: expected one of "
                              f"{', '.join(repr(c) for c in md['choices'])}{extra}")
        return value
    if value is None:
        if md.get("optional"):
            return None
        raise ConfigError(f"{name} is required: expected {_range_text(md)}")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name} = {value!r} has the wrong type: expected {_range_text(md)}")
    if kind == "int":
        if isinstance(value, float):
            if not value.is_integer():
                raise ConfigError(f"{name} = {value!r} is not an integer: expected "
                                  f"{_range_text(md)}")
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{name} = {value!r} is not finite: expected {_range_text(md)}")
    lo, hi = md["lo"], md["hi"]
    if lo is not None and (value < lo or (md["lo_open"] and value == lo)):
        raise ConfigError(f"{name} = {value!r} is out of range: expected {_range_text(md)}")
    if hi is not None and (value > hi or (md["hi_open"] and value == hi)):
        raise ConfigError(f"{name} = {value!r} is out of range: expected {_range_text(md)}")
    return value


def check_keys(given: Mapping[str, Any], allowed, where: str) -> None:
    """Raise :class:`ConfigError` for the first key of ``given`` not in ``allowed``.

    The message names ``where`` (e.g. ``"[model]"`` of a scene file) and suggests the closest
    accepted key.
    """
    allowed = list(allowed)
    for key in given:
        if key not in allowed:
            hint = difflib.get_close_matches(key, allowed, n=1)
            extra = f"; did you mean {hint[0]!r}?" if hint else ""
            raise ConfigError(f"unknown key {key!r} in {where}{extra} (accepted: "
                              f"{', '.join(allowed)})")


class Config:
    """Mixin: validation from field metadata, dict round trip, construction from a table."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            if "kind" in f.metadata:
                value = _coerce(f.name, getattr(self, f.name), f.metadata)
                object.__setattr__(self, f.name, value)
        self._check()

    def _check(self) -> None:
        """Cross-field checks (overridden where needed)."""

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON/TOML-compatible dict of all fields (``None`` kept as ``None``)."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, Mapping):
                value = {k: dict(v) if isinstance(v, Mapping) else v for k, v in value.items()}
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, table: Mapping[str, Any] | None = None, where: str | None = None):
        """Build from a mapping; unknown keys raise :class:`ConfigError` with a hint."""
        table = dict(table or {})
        check_keys(table, [f.name for f in dataclasses.fields(cls)], where or cls.__name__)
        if where is None:
            return cls(**table)
        try:
            return cls(**table)
        except ConfigError as err:          # name the file and section the value came from
            raise ConfigError(f"{where}: {err}") from None

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        check_keys(changes, [f.name for f in dataclasses.fields(self)], type(self).__name__)
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class JunctionParams(Config):
    """Parameters of the single-junction model (SPEC §1, paper Table S1).

    Units: length a, time t* = ζ/k, force k a.

    Attributes
    ----------
    k : float
        Maxwell spring constant (units of k; 1 by definition).
    B : float
        Elastic-barrier spring constant, rest length a (k).
    beta : float
        Activity β (k a).
    T_ext : float
        External tension (k a).
    tau_v, tau_m : float
        Viscoelastic and myosin time scales (t*).
    m0 : float
        Reference myosin level (dimensionless).
    T_star : float
        Threshold tension T* (k a).
    k0 : float or None
        Slope of F(T) at T* (1/(k a)); ``None`` means 2/T*.
    alpha : float
        Tension-independent unbinding rate α.
    zeta : float
        Friction ζ (1 by the choice of t*).
    a : float
        Barrier rest length (the unit of length).
    l_init, l0_init, m_init : float
        Initial junction length (a), rest length (a) and myosin.
    """

    k: float = field(default=1.0, metadata=numeric(0.0, lo_open=True, units="k"))
    B: float = field(default=0.0, metadata=numeric(0.0, units="k"))
    beta: float = field(default=2.5, metadata=numeric(0.0, units="k a"))
    T_ext: float = field(default=0.5, metadata=numeric(units="k a"))
    tau_v: float = field(default=10.0, metadata=numeric(0.0, lo_open=True, units="t*"))
    tau_m: float = field(default=10.0, metadata=numeric(0.0, lo_open=True, units="t*"))
    m0: float = field(default=0.5, metadata=numeric(0.0))
    T_star: float = field(default=0.3, metadata=numeric(units="k a"))
    k0: float | None = field(default=None, metadata=numeric(0.0, lo_open=True, optional=True))
    alpha: float = field(default=1.0, metadata=numeric(0.0, lo_open=True))
    zeta: float = field(default=1.0, metadata=numeric(0.0, lo_open=True))
    a: float = field(default=1.0, metadata=numeric(0.0, lo_open=True, units="a"))
    l_init: float = field(default=1.0, metadata=numeric(0.0, units="a"))
    l0_init: float = field(default=1.0, metadata=numeric(0.0, units="a"))
    m_init: float = field(default=0.5, metadata=numeric(0.0))

    def _check(self):
        if self.k0 is None:
            if self.T_star <= 0:
                raise ConfigError(f"k0 is unset and T_star = {self.T_star!r}: k0 = 2/T_star "
                                  "needs T_star > 0; set k0 explicitly")
            object.__setattr__(self, "k0", 2.0 / self.T_star)


@dataclass(frozen=True)
class ModelParams(Config):
    """Parameters of the vertex model with active junctions (SPEC §2, paper Table S2).

    Units: length a, time t* = ζ/(Γ + k), force f* = (Γ + k) a.  ``kappa``, ``gamma``,
    ``A0``, ``P0`` and ``beta`` can be overridden per cell type through ``type_overrides``,
    e.g. ``{"buffer": {"beta": 0.3}}``; by default active cells have ``beta``, buffer cells
    ``buffer_factor * beta`` and passive cells 0.

    Attributes
    ----------
    kappa : float
        Area modulus κ (f*/a³).
    gamma : float
        Perimeter modulus Γ (f*/a).
    k : float
        Maxwell spring constant per side (f*/a); a junction has k_e = 2k (SPEC §2).
    A0, P0 : float
        Preferred area (a²) and perimeter (a).
    zeta : float
        Vertex friction ζ (f* t*/a).
    beta : float
        Activity β of active cells (f*).
    buffer_factor : float
        Activity of buffer cells relative to ``beta``.
    f_pull : float
        Pulling force on each pulled boundary vertex (f*).
    tau_v, tau_m : float
        Viscoelastic and myosin time scales (t*).
    T_star : float
        Threshold tension T* (f*).
    k0 : float or None
        Steepness of F(T) (1/f*); ``None`` means 2/T*.
    m0 : float
        Reference myosin level.
    M : float
        Myosin pool per cell.
    noise : float
        Myosin noise strength f (⟨η η'⟩ = f δ(t − t')); 0 switches noise off.
    alpha : float
        Tension-independent unbinding rate α.
    l_T1 : float
        Collapse threshold of a junction (a).
    split_factor : float
        Length of a new junction after a split, in units of ``l_T1`` (1.1 in the paper).
    min_corner : float
        A cell corner narrower than this (degrees) is pinched: the shorter of its two sides
        collapses onto the far end of that side (:mod:`t1taichi.mesh.rules`, docs/MODEL.md
        "Pinched corners"); 0 switches the rule off, and with it the rule that moves a
        collapse's merged vertex off the midpoint where the midpoint would fold the mesh
        ("Where the ends merge").
    convention : {"reference", "paper"}
        Tension form: the reference code's per-side form (default, SPEC §2) or the printed
        eq. (S12) (full β on each side, k_e = k).
    t1_rule : {"spec", "reference"}
        Tension of the virtual junction in the four-fold vertex test. "spec" (SPEC §3): the l0
        and myosin the new junction would get (forward: 1.1 l_T1 and m0; backward: the stored
        values). "reference": what the authors' code does (forward: l0 = 0 and myosin 0;
        backward: l0 = 0 and the stored myosins' mean; a backward split then restores l0 = 0).
    type_overrides : mapping
        Per-cell-type overrides of ``kappa``, ``gamma``, ``A0``, ``P0``, ``beta``.
    """

    kappa: float = field(default=1.0, metadata=numeric(0.0, units="f*/a^3"))
    gamma: float = field(default=0.5, metadata=numeric(0.0, units="f*/a"))
    k: float = field(default=0.5, metadata=numeric(0.0, units="f*/a"))
    A0: float = field(default=3.0 * math.sqrt(3.0) / 2.0, metadata=numeric(0.0, lo_open=True,
                                                                        units="a^2"))
    P0: float = field(default=6.0, metadata=numeric(0.0, units="a"))
    zeta: float = field(default=1.0, metadata=numeric(0.0, lo_open=True))
    beta: float = field(default=0.8, metadata=numeric(0.0, units="f*"))
    buffer_factor: float = field(default=0.5, metadata=numeric(0.0))
    f_pull: float = field(default=0.15, metadata=numeric(0.0, units="f*"))
    tau_v: float = field(default=20.0, metadata=numeric(0.0, lo_open=True, units="t*"))
    tau_m: float = field(default=100.0, metadata=numeric(0.0, lo_open=True, units="t*"))
    T_star: float = field(default=0.3, metadata=numeric(units="f*"))
    k0: float | None = field(default=None, metadata=numeric(0.0, lo_open=True, optional=True))
    m0: float = field(default=0.5, metadata=numeric(0.0))
    M: float = field(default=6.0, metadata=numeric(0.0))
    noise: float = field(default=1.0, metadata=numeric(0.0))
    alpha: float = field(default=0.1, metadata=numeric(0.0))
    l_T1: float = field(default=0.02, metadata=numeric(0.0, lo_open=True, units="a"))
    split_factor: float = field(default=1.1, metadata=numeric(1.0, lo_open=True))
    min_corner: float = field(default=5.0, metadata=numeric(0.0, 45.0, units="deg"))
    convention: str = field(default="reference", metadata=choice("reference", "paper"))
    t1_rule: str = field(default="spec", metadata=choice("spec", "reference"))
    type_overrides: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

    def _check(self):
        if self.k0 is None:
            if self.T_star <= 0:
                raise ConfigError(f"k0 is unset and T_star = {self.T_star!r}: k0 = 2/T_star "
                                  "needs T_star > 0; set k0 explicitly")
            object.__setattr__(self, "k0", 2.0 / self.T_star)
        if not isinstance(self.type_overrides, Mapping):
            raise ConfigError(f"type_overrides = {self.type_overrides!r} has the wrong type: "
                              "expected a table of cell type -> {parameter: value}")
        frozen = {}
        for tname, table in self.type_overrides.items():
            check_keys({tname: None}, CELL_TYPES, "type_overrides")
            if not isinstance(table, Mapping):
                raise ConfigError(f"type_overrides.{tname} = {table!r} has the wrong type: "
                                  "expected a table {parameter: value}")
            check_keys(table, PER_CELL_PARAMS, f"type_overrides.{tname}")
            clean = {}
            for key, value in table.items():
                md = next(f.metadata for f in dataclasses.fields(self) if f.name == key)
                clean[key] = _coerce(f"type_overrides.{tname}.{key}", value, md)
            frozen[tname] = MappingProxyType(clean)
        object.__setattr__(self, "type_overrides", MappingProxyType(frozen))

    def per_type(self, name: str) -> dict[str, float]:
        """Resolved ``kappa, gamma, A0, P0, beta`` of one cell type."""
        check_keys({name: None}, CELL_TYPES, "cell types")
        beta = {CellType.PASSIVE: 0.0, CellType.BUFFER: self.buffer_factor * self.beta,
                CellType.ACTIVE: self.beta}[CellType[name.upper()]]
        out = {"kappa": self.kappa, "gamma": self.gamma, "A0": self.A0, "P0": self.P0,
               "beta": beta}
        out.update(self.type_overrides.get(name, {}))
        return out

    def __hash__(self):
        return hash(tuple((k, v) for k, v in self.to_dict().items() if k != "type_overrides"))


@dataclass(frozen=True)
class Protocol(Config):
    """The two-phase protocol (SPEC §4, paper Materials and Methods).

    Phase 1 pulls for ``t_pull`` with β = 0 and l0 frozen (myosin kinetics and noise run);
    phase 2 switches activity and viscoelasticity on for ``t_active``, pulling throughout.

    Attributes
    ----------
    t_pull : float
        Duration of phase 1 (t*).
    t_active : float or None
        Duration of phase 2 (t*); ``None`` means max(1600, 10 τ_m, 10 τ_v).
    dt : float
        Time step of phase 2 (t*).
    dt_pull : float or None
        Time step of phase 1; ``None`` means ``dt`` (the authors' scripts use 0.1).
    dt_min : float or None
        ``None``: fixed steps.  Otherwise the run is adaptive (:mod:`t1taichi.engine.adaptive`):
        each step takes one of dt, dt/2, dt/4, …, dt_min (and the same fractions of
        ``dt_pull`` in phase 1), chosen on the device from the stability limits of the current
        state and the largest vertex move ``dt_move``.  ``dt / dt_min`` must be a power of
        two, at most 2**12.  The step counter then counts ticks of dt_min (of
        ``dt_pull · dt_min / dt`` in phase 1), and ``record.every`` still counts steps of dt.
    dt_max : float or None
        Largest step of an adaptive run (t*): dt, dt/2, … (``None``: dt).  The noise path is
        that of a fixed-step run at dt whatever dt_max is, so runs with different dt_max
        sample the same Brownian path.
    dt_safety : float
        An adaptive step stays below ``dt_safety`` times every stability limit.
    dt_move : float or None
        Largest vertex move of one adaptive step (a): an accuracy bound in the manner of
        Chaste's vertex simulations; ``None``: ``dt_safety · max_move · l_T1`` (the jump
        guard's limit with the safety factor).
    """

    t_pull: float = field(default=1000.0, metadata=numeric(0.0, units="t*"))
    t_active: float | None = field(default=None, metadata=numeric(0.0, optional=True,
                                                               units="t*"))
    dt: float = field(default=0.01, metadata=numeric(0.0, lo_open=True, units="t*"))
    dt_pull: float | None = field(default=None, metadata=numeric(0.0, lo_open=True,
                                                              optional=True, units="t*"))
    dt_min: float | None = field(default=None, metadata=numeric(0.0, lo_open=True,
                                                             optional=True, units="t*"))
    dt_max: float | None = field(default=None, metadata=numeric(0.0, lo_open=True,
                                                             optional=True, units="t*"))
    dt_safety: float = field(default=0.5, metadata=numeric(0.0, 1.0, lo_open=True))
    dt_move: float | None = field(default=None, metadata=numeric(0.0, lo_open=True,
                                                              optional=True, units="a"))

    #: log2 of the largest ratio dt / dt_min of an adaptive run (engine.state.MAX_LEVELS).
    MAX_LEVELS = 12

    def _check(self):
        if self.dt_min is None:
            for name in ("dt_max", "dt_move"):
                if getattr(self, name) is not None:
                    raise ConfigError(f"{name} = {getattr(self, name)!r} needs an adaptive "
                                      "step: set dt_min too (or leave it unset)")
            return
        self._power_of_two("dt_min", self.dt / self.dt_min)
        if self.dt_max is not None:
            if not self.dt_min <= self.dt_max <= self.dt:
                raise ConfigError(f"dt_max = {self.dt_max!r} is out of range: expected "
                                  f"dt_min = {self.dt_min!r} <= dt_max <= dt = {self.dt!r}")
            self._power_of_two("dt_max", self.dt / self.dt_max)

    def _power_of_two(self, name: str, ratio: float) -> None:
        k = round(math.log2(ratio)) if ratio >= 1 else -1
        if k < 0 or k > self.MAX_LEVELS or abs(ratio - 2.0**k) > 1e-9 * ratio:
            raise ConfigError(f"{name} = {getattr(self, name)!r} is not accepted: dt / {name} "
                              f"= {ratio:.6g} must be a power of two from 1 to "
                              f"{2**self.MAX_LEVELS} (e.g. {name} = {self.dt / 8:.6g})")

    @property
    def levels(self) -> int:
        """K with dt_min = dt / 2**K (0: fixed steps)."""
        return 0 if self.dt_min is None else round(math.log2(self.dt / self.dt_min))

    @property
    def ticks_per_step(self) -> int:
        """Step-counter ticks in one step of dt (2**levels; 1 for fixed steps)."""
        return 1 << self.levels

    @property
    def max_level(self) -> int:
        """The level of dt_max: dt_max = dt_min · 2**max_level."""
        if self.dt_max is None:
            return self.levels
        return self.levels - round(math.log2(self.dt / self.dt_max))

    def t_active_for(self, params: ModelParams) -> float:
        """Phase-2 duration: ``t_active`` or max(1600, 10 τ_m, 10 τ_v)."""
        if self.t_active is not None:
            return self.t_active
        return float(max(1600.0, 10.0 * params.tau_m, 10.0 * params.tau_v))

    @property
    def pull_dt(self) -> float:
        """Time step of phase 1."""
        return self.dt if self.dt_pull is None else self.dt_pull

    def tick(self, phase: int) -> float:
        """Time (t*) of one step-counter tick in ``phase``: its dt, divided by 2**levels."""
        return (self.pull_dt if phase == 1 else self.dt) / self.ticks_per_step

    def n_pull_steps(self) -> int:
        """Number of phase-1 steps (ticks when adaptive): ``t_pull`` over the tick, rounded to
        the nearest integer."""
        return int(round(self.t_pull / self.tick(1)))

    def n_active_steps(self, params: ModelParams) -> int:
        """Number of phase-2 steps (ticks when adaptive)."""
        return int(round(self.t_active_for(params) / self.tick(2)))


@dataclass(frozen=True)
class RunOptions(Config):
    """How a simulation runs (not what it simulates).

    Attributes
    ----------
    arch : {"auto", "cpu", "gpu"}
        Taichi backend; "auto" takes a GPU when there is one.
    precision : {"f64", "f32"}
        Floating-point precision of the device fields.
    engine : {"auto", "serial", "parallel"}
        Step engine: one kernel advancing many steps serially (small tissues on a CPU) or one
        fused parallel kernel per step (large tissues, GPU); "auto" chooses by size and arch.
    layout : {"auto", "input", "spatial"}
        Element numbering on the device: "input" keeps the mesh's; "spatial" renumbers cells
        along a Hilbert curve and vertices and junctions by first use
        (:func:`t1taichi.mesh.layout.spatial_order`), so that neighbours in space are
        neighbours in memory; "auto" (default) is "spatial" for meshes of more than 20 000
        cells (not packed ensembles), where a random numbering costs the parallel engine
        1.9–3.5× per step at 10⁵ cells and 5.3× at 10⁶ (docs/PERFORMANCE.md), and "input"
        otherwise.  The simulation, its snapshots and files then use the new numbering;
        :attr:`~t1taichi.simulation.Simulation.renumbering` maps it back.
    seed : int
        Seed of the counter-based noise generator.
    batch_steps : int
        Steps per device batch between host checks of the error / topology flags.
    integrator : {"exp", "euler", "heun"}
        "exp" (default): exact exponential updates of l0 and myosin (Ornstein–Uhlenbeck with
        frozen tension) with Euler vertices; "euler": the paper's and the reference code's
        forward Euler / Euler–Maruyama (the ``*_authors`` and ``*_paper`` scenes pin it);
        "heun": the "exp" step as predictor, then a corrector in every variable (vertices by
        the trapezoid rule, myosin and l0 by their exact steps with the coefficients of the
        step start and of the prediction averaged): second order, ≈ 2.2× the cost of a step
        of "euler" ("exp": 1.2×).  Why "exp" is the default and when "heun" pays (measured):
        docs/ACCURACY.md — "exp" is 1.6–2.6× more efficient than "euler" for the mechanics
        and its myosin and rest-length updates (and "heun"'s) cannot blow up (slack
        junctions, τ_m or τ_v of a few dt: docs/STABILITY.md).
    noise_substeps : int
        Brownian increments per step (the path is defined on a grid ``dt / noise_substeps``:
        halving dt while doubling this refines the same noise path).
    max_move : float
        Stability guard: a vertex moving further than ``max_move * l_T1`` in one step stops
        the run.
    myosin_guard : float
        Stability guard: |m| on a half-edge above ``myosin_guard · max(1, M, m0, the largest
        initial |m|)`` stops the run as diverged.  The default 10 is never reached by a stable
        run and is reached within a few steps by an unstable update.  Forward Euler at the
        authors' pull-phase dt = 0.1 overshoots on the slack junctions of their random input
        (F(T) ≈ 2400, |m| up to ≈ 370 for a few steps, then it decays; β = 0 then, so myosin
        does not act on the mechanics): their scene files raise it (docs/STABILITY.md).
    local_dt : {"warn", "error"}
        What a step above a tense junction's local stability limit ζ l/T does (no guard
        catches it: the junction can be thrown back instead of collapsing, docs/STABILITY.md):
        "warn" once per simulation at the end of the run (``StabilityWarning``), or "error":
        stop there with a :class:`~t1taichi.errors.SimulationError` (``kind="local_dt"``),
        the state before that step kept.
    topology : bool
        T1 transitions on (False makes them impossible, e.g. for benchmarks).
    device_t1 : bool
        Collapses of interior junctions and the backward splits that undo them run in the
        kernels, so flicker never leaves the device (:mod:`t1taichi.engine.flicker`); False
        makes every topology change a host pass (the same rules; results agree to round-off).
    validate_topology : bool
        Run ``Tissue.validate()`` after every topology change.
    threads : int or None
        CPU threads for Taichi (None: Taichi's default).
    """

    arch: str = field(default="auto", metadata=choice("auto", "cpu", "gpu"))
    precision: str = field(default="f64", metadata=choice("f64", "f32"))
    engine: str = field(default="auto", metadata=choice("auto", "serial", "parallel"))
    layout: str = field(default="auto", metadata=choice("auto", "input", "spatial"))
    seed: int = field(default=0, metadata=numeric(0, 2**31 - 1, integer=True))
    batch_steps: int = field(default=2000, metadata=numeric(1, integer=True))
    integrator: str = field(default="exp", metadata=choice("euler", "exp", "heun"))
    noise_substeps: int = field(default=1, metadata=numeric(1, 2**16, integer=True))
    max_move: float = field(default=1.0, metadata=numeric(0.0, lo_open=True))
    myosin_guard: float = field(default=10.0, metadata=numeric(1.0))
    local_dt: str = field(default="warn", metadata=choice("warn", "error"))
    topology: bool = True
    device_t1: bool = True
    validate_topology: bool = False
    threads: int | None = field(default=None, metadata=numeric(1, 1024, integer=True,
                                                            optional=True))

    def _check(self):
        for name in ("topology", "device_t1", "validate_topology"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} = {getattr(self, name)!r} has the wrong type: "
                                  "expected true or false")


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file into a dict; a syntax error names the file and the line."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: invalid TOML: {err}") from None
