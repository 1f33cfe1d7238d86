"""Scenes: a mesh, its parameters, the protocol, recording and rendering (SPEC §4, §6).

A scene is either built in (``"hex"``: the paper's 158-cell hexagonal inclusion, Figs. 2–5;
``"random"``: the 600-cell centroidal-Voronoi patch, Figs. 6–7) or a TOML file::

    [scene]
    name = "fig2_paper"
    description = "Fig. 2 as in the paper's text"

    [mesh]
    source = "hex"            # "hex", "random" or "json"
    # hex:    n_columns = 15, n_rows = 11
    # random: n_cells = 600, seed = 0
    # json:   path = "../shared/data/ajm_honeycomb_14LR.json" (relative to this file),
    #         use_file_A0 = false (take each face's A0 from the file)

    [model]                   # t1taichi.config.ModelParams
    beta = 0.8
    f_pull = 0.15
    [model.type_overrides.buffer]
    beta = 0.4

    [protocol]                # t1taichi.config.Protocol
    dt = 0.01

    [run]                     # t1taichi.config.RunOptions
    seed = 1

    [record]                  # HDF5 trajectory
    every = 1000              # steps between frames
    path = "out/fig2.h5"

    [render]                  # movie from the recorded frames
    movie = "out/fig2.mp4"
    color = "myosin"          # or "tension"
    fill = "type"             # or "myosin"

Unknown sections and keys are errors with a "did you mean" hint; every value is validated by
the configuration dataclasses.

Examples
--------
>>> from t1taichi.scenes import load_scene
>>> scene = load_scene("hex", overrides={"model.beta": 0.6})
>>> scene.params.beta, scene.tissue.n_cells
(0.6, 158)
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from t1taichi.config import (
    Config,
    ConfigError,
    ModelParams,
    Protocol,
    RunOptions,
    check_keys,
    choice,
    load_toml,
    numeric,
)

__all__ = ["Scene", "RecordOptions", "RenderOptions", "load_scene", "BUILTIN_SCENES",
           "parse_set"]


@dataclass(frozen=True)
class RecordOptions(Config):
    """HDF5 recording of a run.

    Attributes
    ----------
    every : int
        Steps between frames.
    path : str or None
        Output file (the command line's ``-o`` takes precedence).
    compression : {"auto", "gzip", "lzf", "none"}
        Filter of the recorded arrays (:class:`t1taichi.io.Recorder`): "auto" compresses the
        topology and stores the floating-point state raw.
    """

    every: int = field(default=1000, metadata=numeric(1, integer=True))
    path: str | None = None
    compression: str = field(default="auto", metadata=choice("auto", "gzip", "lzf", "none"))


@dataclass(frozen=True)
class RenderOptions(Config):
    """Movie of a run, rendered from its recorded frames.

    Attributes
    ----------
    movie : str or None
        ``.mp4`` path or a directory for PNG frames (``--movie`` takes precedence).
    color : {"myosin", "tension"}
        Junction colouring.
    fill : {"type", "myosin"}
        Cell fill: by type or by m_act.
    size : int
        Frame width and height in pixels.
    fps : int
    backend : {"auto", "raster", "ggui", "mpl"}
    """

    movie: str | None = None
    color: str = field(default="myosin", metadata=choice("myosin", "tension"))
    fill: str = field(default="type", metadata=choice("type", "myosin"))
    size: int = field(default=1024, metadata=numeric(16, 8192, integer=True))
    fps: int = field(default=10, metadata=numeric(1, 240, integer=True))
    backend: str = field(default="auto", metadata=choice("auto", "raster", "ggui", "mpl"))


@dataclass
class Scene:
    """Everything needed to run one simulation (see the module docstring)."""

    name: str
    tissue: Any
    params: ModelParams
    protocol: Protocol
    options: RunOptions
    record: RecordOptions
    render: RenderOptions
    mesh: dict
    description: str = ""
    cell_params: dict | None = None
    source: str = "builtin"

    def info(self) -> dict:
        """Plain description written into output files."""
        return {"name": self.name, "description": self.description, "source": self.source,
                "mesh": self.mesh}

    @property
    def record_ticks(self) -> int:
        """``record.every`` in step-counter ticks (steps of dt; 2**levels ticks each when the
        step is adaptive)."""
        return self.record.every * self.protocol.ticks_per_step

    def simulation(self, observers=()):
        """A :class:`~t1taichi.simulation.Simulation` of this scene."""
        from t1taichi.simulation import Simulation

        return Simulation(self.tissue, self.params, self.protocol, self.options,
                          cell_params=self.cell_params, observers=observers,
                          scene=self.info())


#: Built-in scenes: name -> (mesh table, model table, run table, description).  The random
#: patch allows moves of 5 l_T1 per step (0.1 a): at β ≈ 0.7 cables of myosin ≈ 4 pull
#: vertices by ≈ 2 f*, 0.02 a per step, which the default (1 l_T1) would stop although the
#: step is stable (docs/STABILITY.md); crossings are caught by their own guard.
BUILTIN_SCENES = {
    "hex": ({"source": "hex"}, {"beta": 0.8, "f_pull": 0.15}, {},
            "hexagonal inclusion, 158 cells (paper Figs. 2-5, parameters of the text)"),
    "random": ({"source": "random", "n_cells": 600, "seed": 0}, {"beta": 0.5, "f_pull": 0.2},
               {"max_move": 5.0},
               "random centroidal-Voronoi patch, 600 cells (paper Figs. 6-7)"),
}

SCENE_SECTIONS = ("scene", "mesh", "model", "protocol", "run", "record", "render")
MESH_KEYS = {
    "hex": ("source", "n_columns", "n_rows"),
    "random": ("source", "n_cells", "seed", "box"),
    "json": ("source", "path", "use_file_A0"),
}


def parse_set(items) -> dict[str, Any]:
    """``["model.beta=0.6", "run.engine=serial"]`` -> ``{"model.beta": 0.6, ...}``.

    Values are read as TOML values (numbers, booleans, quoted strings); anything else is kept
    as a string.
    """
    from t1taichi.config import tomllib

    out = {}
    for item in items or ():
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected section.key=value")
        key, raw = item.split("=", 1)
        key = key.strip()
        if "." not in key:
            raise ConfigError(f"--set {item!r}: expected section.key=value (sections: "
                              f"{', '.join(SCENE_SECTIONS)})")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()
        out[key] = value
    return out


def _apply_overrides(tables: dict, overrides: dict) -> None:
    for key, value in (overrides or {}).items():
        parts = key.split(".")
        check_keys({parts[0]: None}, SCENE_SECTIONS, "the scene (--set)")
        node = tables.setdefault(parts[0], {})
        for p in parts[1:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value


def load_scene(name_or_path: str | Path, overrides: dict | None = None) -> Scene:
    """Build a scene from a built-in name or a TOML file.

    Parameters
    ----------
    name_or_path : str or Path
        ``"hex"``, ``"random"``, a ``.toml`` scene file, or a ``.json`` mesh in the reference
        code's format (run with the default model and protocol).
    overrides : dict, optional
        Dotted keys (``"model.beta"``, ``"run.seed"``, ``"mesh.n_cells"``) that replace
        values of the scene, e.g. from the command line.

    Raises
    ------
    ConfigError
        Unknown scene, section or key, a wrong type, an out-of-range value, an empty scene
        file, a missing mesh file, or one that is not a mesh or has no cells; the message
        names the file, the key and what is accepted.
    """
    text = str(name_or_path)
    if text in BUILTIN_SCENES:
        mesh, model, run, desc = BUILTIN_SCENES[text]
        tables = {"scene": {"name": text, "description": desc}, "mesh": dict(mesh),
                  "model": dict(model), "run": dict(run)}
        base, where, source = Path.cwd(), f"built-in scene {text!r}", "builtin"
    elif Path(text).suffix == ".json":
        path = Path(text)
        tables = {"scene": {"name": path.stem, "description": f"the mesh {path}"},
                  "mesh": {"source": "json", "path": str(path.resolve())}}
        base, where, source = Path.cwd(), str(path), str(path)
    else:
        path = Path(text)
        if path.suffix != ".toml" and not path.exists():
            hint = ", ".join(repr(n) for n in BUILTIN_SCENES)
            raise ConfigError(f"scene {text!r} is neither a built-in scene ({hint}), a .toml "
                              "scene file nor a .json mesh")
        tables = load_toml(path)
        if not tables:
            raise ConfigError(f"{path}: empty scene file (no tables); a scene sets at least "
                              "its [mesh] (see demos/scenes/ for examples)")
        base, where, source = path.parent, str(path), str(path)
    tables = copy.deepcopy(tables)
    _apply_overrides(tables, overrides)
    check_keys(tables, SCENE_SECTIONS, where)
    for sec, table in tables.items():
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: [{sec}] must be a table, got {table!r}")
    sc = tables.get("scene", {})
    check_keys(sc, ("name", "description"), f"{where} [scene]")
    params = ModelParams.from_dict(tables.get("model"), where=f"{where} [model]")
    protocol = Protocol.from_dict(tables.get("protocol"), where=f"{where} [protocol]")
    options = RunOptions.from_dict(tables.get("run"), where=f"{where} [run]")
    record = RecordOptions.from_dict(tables.get("record"), where=f"{where} [record]")
    render = RenderOptions.from_dict(tables.get("render"), where=f"{where} [render]")
    mesh_table = dict(tables.get("mesh", {"source": "hex"}))
    tissue, cell_params, mesh_info = _build_mesh(mesh_table, base, f"{where} [mesh]", params)
    if tissue.n_cells == 0:
        raise ConfigError(f"{where} [mesh]: the mesh has no cells; nothing to simulate")
    return Scene(name=str(sc.get("name", Path(text).stem)), tissue=tissue, params=params,
                 protocol=protocol, options=options, record=record, render=render,
                 mesh=mesh_info, description=str(sc.get("description", "")),
                 cell_params=cell_params, source=source)


def _int(table, key, default, where, lo=1):
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ConfigError(f"{where}: {key} = {value!r} is not accepted: expected an integer "
                          f">= {lo}")
    return value


def _build_mesh(table: dict, base: Path, where: str, params: ModelParams):
    from t1taichi import mesh

    src = table.get("source", "hex")
    if src not in MESH_KEYS:
        check_keys({src: None}, MESH_KEYS, f"{where} source")
    check_keys(table, MESH_KEYS[src], f"{where} (source = {src!r})")
    info = {"source": src}
    cell_params = None
    if src == "hex":
        nc = _int(table, "n_columns", 15, where)
        nr = _int(table, "n_rows", 11, where, lo=2)
        tissue = mesh.hexagonal_patch(n_columns=nc, n_rows=nr)
        info.update(n_columns=nc, n_rows=nr)
    elif src == "random":
        n = _int(table, "n_cells", 600, where, lo=4)
        seed = _int(table, "seed", 0, where, lo=0)
        box = table.get("box")
        if box is not None and (isinstance(box, bool) or not isinstance(box, (int, float))
                                or not box > 0):
            raise ConfigError(f"{where}: box = {box!r} is not accepted: expected a number > 0")
        tissue = mesh.random_patch(n_cells=n, seed=seed, box=box)
        info.update(n_cells=n, seed=seed, box=box)
    else:
        if "path" not in table:
            raise ConfigError(f"{where}: source = 'json' needs path = \"file.json\"")
        path = Path(table["path"])
        if not path.is_absolute():
            path = (base / path).resolve()
        if not path.exists():
            hint = mesh.authors_mesh_hint(path)
            raise ConfigError(f"{where}: mesh file {table['path']!r} not found (looked for "
                              f"{path})" + (f"; {hint}" if hint else ""))
        try:
            tissue, extras = mesh.read_ajm_json(path, return_extras=True)
        except mesh.MeshError as err:      # names the file and the record already
            raise ConfigError(str(err)) from None
        use_a0 = table.get("use_file_A0", False)
        if not isinstance(use_a0, bool):
            raise ConfigError(f"{where}: use_file_A0 = {use_a0!r}: expected true or false")
        if use_a0:
            cell_params = {"A0": np.asarray(extras["A0"], np.float64)}
        info.update(path=str(path), use_file_A0=use_a0)
    return tissue, cell_params, info
