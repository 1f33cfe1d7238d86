"""The sweep file: a scene, a grid of parameter values, seeds, outputs (SPEC §8).

A sweep file is TOML (docs/SWEEPS.md)::

    [sweep]
    scene = "hex"                   # built-in scene, or a scene file relative to this file
    name = "beta_fpull"             # optional; default: the file's stem
    seeds = [1, 2, 3]               # or n_seeds = 4 (seeds seed_start, seed_start + 1, ...)
    pack = 1                        # optional: run up to this many seeds of a grid point as
                                    # one packed simulation (rows as lone runs give them)

    [grid]                          # dotted scene keys -> lists; the full product is run
    "model.beta" = [0.0, 0.4, 0.8]
    "model.f_pull" = [0.1, 0.15]

    [fixed]                         # dotted overrides applied to every point
    "protocol.t_active" = 400.0

    [output]
    trajectories = false            # one HDF5 trajectory per point
    analysis = true                 # true, false, or "package.module:function"

Keys are checked when the file is read, with "did you mean" hints; values are checked by the
scene's own validation when a point runs, so a point with an invalid value fails alone
(status "failed") while the others complete.

Every point has a stable id: a hash of the scene, all its overrides (fixed and grid values)
and its seed.  The same point in an edited sweep keeps its id, so a resumed sweep never redoes
it; a point whose fixed values changed gets a new id and is run again.

Examples
--------
>>> from t1taichi.sweep.spec import SweepSpec
>>> spec = SweepSpec.from_dict({"sweep": {"scene": "hex", "seeds": [1, 2]},
...                             "grid": {"model.beta": [0.4, 0.8]}})
>>> [(p.params["model.beta"], p.seed) for p in spec.points()]
[(0.4, 1), (0.4, 2), (0.8, 1), (0.8, 2)]
>>> len(spec.points()[0].id)
12
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

from t1taichi.config import (
    CELL_TYPES,
    PER_CELL_PARAMS,
    ConfigError,
    ModelParams,
    Protocol,
    RunOptions,
    check_keys,
    load_toml,
)

__all__ = ["SweepSpec", "Point", "OutputOptions", "load_sweep", "check_scene_key"]

_SECTIONS = ("sweep", "grid", "fixed", "output")
_SWEEP_KEYS = ("scene", "name", "description", "seeds", "n_seeds", "seed_start", "pack")
_OUTPUT_KEYS = ("trajectories", "analysis")
#: Keys a sweep sets itself and that grid/fixed may therefore not set.
_RESERVED = {
    "run.seed": "set the seeds in [sweep] (seeds = [...] or n_seeds = N), not run.seed",
    "record.path": "trajectories are written by the sweep: set [output] trajectories = true",
}


@dataclass(frozen=True)
class OutputOptions:
    """What each point writes besides its row of the results table.

    Attributes
    ----------
    trajectories : bool
        Write each point's HDF5 trajectory to ``<out>/trajectories/<point id>.h5``.
    analysis : bool or str
        Run an analysis on each point and add its numbers (``analysis.*`` columns): ``True``
        for :func:`t1taichi.sweep.point.default_analysis`, ``False`` for none, or
        ``"package.module:function"`` for a function of the same signature.
    """

    trajectories: bool = False
    analysis: bool | str = True

    def __post_init__(self):
        if not isinstance(self.trajectories, bool):
            raise ConfigError(f"[output] trajectories = {self.trajectories!r}: expected true "
                              "or false")
        a = self.analysis
        if not isinstance(a, bool) and not (isinstance(a, str) and _is_func_ref(a)):
            raise ConfigError(f"[output] analysis = {a!r}: expected true, false or "
                              "\"package.module:function\"")


def _is_func_ref(text: str) -> bool:
    mod, sep, func = text.partition(":")
    return bool(sep) and all(p.isidentifier() for p in mod.split(".")) and func.isidentifier()


@dataclass(frozen=True)
class Point:
    """One simulation of a sweep.

    Attributes
    ----------
    id : str
        12 hex digits, stable across runs (hash of scene, overrides and seed).
    index : int
        Position in the sweep's order (grid product in file order, seeds innermost).
    params : dict
        The grid values of this point, ``{dotted key: value}`` in grid order.
    seed : int or None
        The noise seed (None: the scene's own ``run.seed``).
    overrides : dict
        Everything passed to :func:`t1taichi.scenes.load_scene`: fixed, grid, ``run.seed``.
    """

    id: str
    index: int
    params: dict
    seed: int | None
    overrides: dict


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep (see the module docstring for the file format).

    Attributes
    ----------
    name : str
    scene : str
        A built-in scene name, or the absolute path of a scene file.
    seeds : tuple of int, or None
        None: one point per grid value, with the scene's own seed.
    grid : dict of str to tuple
        Dotted scene key -> values, in file order.
    fixed : dict
        Dotted scene key -> value for every point.
    output : OutputOptions
    description : str
    pack : int
        Up to this many seeds of one grid point run as one packed simulation
        (:mod:`t1taichi.sweep.ensemble`); 1: every point alone.  Rows do not depend on it.
    source : str or None
        The sweep file, if read from one.
    scene_key : str
        What identifies the scene in point ids: the built-in name, or ``file:`` and the hash
        of the scene file's bytes (editing the scene file gives new point ids).
    """

    name: str
    scene: str
    seeds: tuple | None
    grid: dict
    fixed: dict
    output: OutputOptions = field(default_factory=OutputOptions)
    description: str = ""
    pack: int = 1
    source: str | None = None
    scene_key: str = ""

    @classmethod
    def from_dict(cls, tables: dict, base: Path | None = None, where: str = "the sweep",
                  name: str | None = None) -> SweepSpec:
        """Build and validate a sweep from its TOML tables.

        Parameters
        ----------
        tables : dict
            ``{"sweep": {...}, "grid": {...}, "fixed": {...}, "output": {...}}``.
        base : Path, optional
            Directory that a relative scene path is relative to (default: the working
            directory).
        where : str
            Named in error messages (the file).
        name : str, optional
            Default name when ``[sweep] name`` is absent.

        Raises
        ------
        ConfigError
            Unknown section or key (with a hint), a grid key that is not a scene key, a value
            of the wrong shape, a missing scene.
        """
        from t1taichi.scenes import BUILTIN_SCENES

        check_keys(tables, _SECTIONS, where)
        for sec, table in tables.items():
            if not isinstance(table, dict):
                raise ConfigError(f"{where}: [{sec}] must be a table, got {table!r}")
        sw = tables.get("sweep", {})
        check_keys(sw, _SWEEP_KEYS, f"{where} [sweep]")
        if "scene" not in sw:
            raise ConfigError(f"{where} [sweep]: scene is missing (a built-in scene: "
                              f"{', '.join(BUILTIN_SCENES)}, or a scene file)")
        scene_text = sw["scene"]
        if not isinstance(scene_text, str) or not scene_text:
            raise ConfigError(f"{where} [sweep]: scene = {scene_text!r}: expected a scene name "
                              "or a file path")
        if scene_text in BUILTIN_SCENES:
            scene, scene_key = scene_text, scene_text
        else:
            path = Path(scene_text)
            if not path.is_absolute():
                path = (base or Path.cwd()) / path
            path = path.resolve()
            if not path.is_file():
                raise ConfigError(f"{where} [sweep]: scene = {scene_text!r} is neither a "
                                  f"built-in scene ({', '.join(BUILTIN_SCENES)}) nor a file "
                                  f"(looked for {path})")
            scene = str(path)
            scene_key = "file:" + hashlib.sha256(path.read_bytes()).hexdigest()[:16]
        seeds = _seeds(sw, f"{where} [sweep]")
        grid = {}
        for key, values in tables.get("grid", {}).items():
            check_scene_key(key, f"{where} [grid]")
            if not isinstance(values, list) or not values:
                raise ConfigError(f"{where} [grid]: {key!r} = {values!r}: expected a non-empty "
                                  "list of values")
            canon = [_canonical(v) for v in values]
            if len(set(canon)) != len(canon):
                raise ConfigError(f"{where} [grid]: {key!r} lists a value twice: {values!r}")
            grid[key] = tuple(values)
        fixed = dict(tables.get("fixed", {}))
        for key in fixed:
            check_scene_key(key, f"{where} [fixed]")
            if key in grid:
                raise ConfigError(f"{where}: {key!r} is both in [grid] and in [fixed]")
        out = tables.get("output", {})
        check_keys(out, _OUTPUT_KEYS, f"{where} [output]")
        output = OutputOptions(**out)
        sname = sw.get("name", name or (Path(scene_text).stem if scene_key != scene_text
                                        else scene_text))
        if not isinstance(sname, str) or not sname or any(c in sname for c in "/\\"):
            raise ConfigError(f"{where} [sweep]: name = {sname!r}: expected a non-empty name "
                              "without slashes")
        desc = sw.get("description", "")
        if not isinstance(desc, str):
            raise ConfigError(f"{where} [sweep]: description = {desc!r}: expected a string")
        pack = sw.get("pack", 1)
        if isinstance(pack, bool) or not isinstance(pack, int) or pack < 1:
            raise ConfigError(f"{where} [sweep]: pack = {pack!r}: expected an integer >= 1 "
                              "(seeds of a grid point per packed simulation)")
        if pack > 1 and output.trajectories:
            raise ConfigError(f"{where} [sweep]: pack = {pack} needs [output] trajectories = "
                              "false (a packed simulation writes no trajectory per point)")
        return cls(name=sname, scene=scene, seeds=seeds, grid=grid, fixed=fixed,
                   output=output, description=desc, pack=pack, scene_key=scene_key)

    def points(self) -> list[Point]:
        """All points: the grid product in file order, seeds innermost."""
        keys = list(self.grid)
        seeds = self.seeds if self.seeds is not None else (None,)
        out = []
        for values in itertools.product(*(self.grid[k] for k in keys)):
            params = dict(zip(keys, values, strict=True))
            for seed in seeds:
                overrides = dict(self.fixed)
                overrides.update(params)
                if seed is not None:
                    overrides["run.seed"] = seed
                out.append(Point(id=point_id(self.scene_key, overrides, seed),
                                 index=len(out), params=params, seed=seed,
                                 overrides=overrides))
        return out

    @property
    def n_points(self) -> int:
        """Number of points (grid product × seeds)."""
        n = len(self.seeds) if self.seeds is not None else 1
        for values in self.grid.values():
            n *= len(values)
        return n

    def to_dict(self) -> dict:
        """Plain JSON-compatible description (written to ``<out>/sweep.json``)."""
        d = dataclasses.asdict(self)
        d["grid"] = {k: list(v) for k, v in self.grid.items()}
        d["seeds"] = None if self.seeds is None else list(self.seeds)
        return d


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (relative scene paths are relative to the file).

    Raises
    ------
    ConfigError
        A missing file, invalid TOML, or an invalid sweep (:meth:`SweepSpec.from_dict`).
    """
    path = Path(path)
    spec = SweepSpec.from_dict(load_toml(path), base=path.resolve().parent, where=str(path),
                               name=path.stem)
    return dataclasses.replace(spec, source=str(path))


def point_id(scene_key: str, overrides: dict, seed) -> str:
    """12 hex digits of the SHA-256 of the scene key, the overrides and the seed.

    Keys are sorted and values written as canonical JSON (``1`` and ``1.0`` differ; ``0.1``
    and ``0.10`` do not), so the id depends only on what the point simulates.
    """
    body = {"scene": scene_key, "seed": seed,
            "overrides": {k: v for k, v in overrides.items() if k != "run.seed"}}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _canonical(value) -> str:
    try:
        return json.dumps(value, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError):
        raise ConfigError(f"value {value!r} cannot be used in a sweep (expected numbers, "
                          "strings, booleans, or tables of them)") from None


def _seeds(sw: dict, where: str):
    if "seeds" in sw and "n_seeds" in sw:
        raise ConfigError(f"{where}: give seeds = [...] or n_seeds = N, not both")
    if "seed_start" in sw and "n_seeds" not in sw:
        raise ConfigError(f"{where}: seed_start is only used with n_seeds")
    if "seeds" in sw:
        seeds = sw["seeds"]
        if (not isinstance(seeds, list) or not seeds
                or not all(_is_seed(s) for s in seeds)):
            raise ConfigError(f"{where}: seeds = {seeds!r}: expected a non-empty list of "
                              "integers in [0, 2^31 - 1]")
        if len(set(seeds)) != len(seeds):
            raise ConfigError(f"{where}: seeds = {seeds!r} lists a seed twice")
        return tuple(seeds)
    if "n_seeds" in sw:
        n, start = sw["n_seeds"], sw.get("seed_start", 0)
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(f"{where}: n_seeds = {n!r}: expected an integer >= 1")
        if not _is_seed(start) or not _is_seed(start + n - 1):
            raise ConfigError(f"{where}: seed_start = {start!r}: the seeds must be integers in "
                              "[0, 2^31 - 1]")
        return tuple(range(start, start + n))
    return None


def _is_seed(s) -> bool:
    return isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= 2**31 - 1


def check_scene_key(key: str, where: str) -> None:
    """Check that ``key`` is a dotted scene key a sweep may set (``"model.beta"``).

    Accepted: ``scene.*``, ``mesh.*`` (any mesh source's keys), ``model.<field>``,
    ``model.type_overrides.<cell type>.<parameter>``, ``protocol.<field>``, ``run.<field>``
    (not ``run.seed``), ``record.every``/``record.compression``, ``render.<field>``.

    Raises
    ------
    ConfigError
        Naming the key, with a "did you mean" hint.
    """
    from t1taichi.scenes import MESH_KEYS, SCENE_SECTIONS, RecordOptions, RenderOptions

    if not isinstance(key, str) or "." not in key:
        raise ConfigError(f"{where}: {key!r} is not a dotted scene key (section.key, e.g. "
                          "\"model.beta\")")
    if key in _RESERVED:
        raise ConfigError(f"{where}: {key!r}: {_RESERVED[key]}")
    parts = key.split(".")
    section = parts[0]
    check_keys({section: None}, SCENE_SECTIONS, f"{where} {key!r}")
    if section == "model" and parts[1] == "type_overrides":
        if len(parts) != 4:
            raise ConfigError(f"{where}: {key!r}: expected model.type_overrides.<cell "
                              f"type>.<parameter> (cell types {', '.join(CELL_TYPES)})")
        check_keys({parts[2]: None}, CELL_TYPES, f"{where} {key!r}")
        check_keys({parts[3]: None}, PER_CELL_PARAMS, f"{where} {key!r}")
        return
    if len(parts) != 2:
        raise ConfigError(f"{where}: {key!r} has {len(parts)} parts: expected section.key")
    allowed = {
        "scene": ("name", "description"),
        "mesh": sorted({k for keys in MESH_KEYS.values() for k in keys}),
        "model": [f.name for f in dataclasses.fields(ModelParams)],
        "protocol": [f.name for f in dataclasses.fields(Protocol)],
        "run": [f.name for f in dataclasses.fields(RunOptions)],
        "record": [f.name for f in dataclasses.fields(RecordOptions)],
        "render": [f.name for f in dataclasses.fields(RenderOptions)],
    }[section]
    check_keys({parts[1]: None}, allowed, f"{where} [{section}]")

