"""ParaView export: frames as VTK XML PolyData (``.vtp``) and time series (``.pvd``).

The XML is written here with numpy; no VTK library is needed to export.

Cells and junctions go to **two files per frame**, ``<stem>_cells.vtp`` and
``<stem>_junctions.vtp``, both holding all vertices as points.  One PolyData could hold both
(Polys and Lines), but VTK cell data covers every cell of a dataset, so every cell array
would need filler values on the lines and every junction array on the polygons, and ParaView
would colour the polygons with its NaN colour whenever a junction array is shown.  With two
datasets, cells can be coloured by ``cell_type`` and junctions by ``myosin_mean`` at once.
:func:`write_pvd` writes a time series for each: open both ``.pvd`` files in ParaView.

Cells file (``Polys``, one polygon per cell, counter-clockwise)
    cell data ``cell_type`` (Int8: 0 passive, 1 buffer, 2 active), ``m_act`` (m_act^C, the
    sum of the cell's side of the myosin over its junctions), ``area`` (a²), ``n_sides``.
Junctions file (``Lines``, one two-point line per junction, ordered as ``edge_vertices``)
    cell data ``myosin_1``, ``myosin_2`` (the two sides, aligned with ``cell_1``,
    ``cell_2`` = ``edge_cells``, −1 outside), ``myosin_mean`` (mean over the sides that face
    a cell, as the renderer colours it), ``tension`` (f*), ``l0`` and ``length`` (a).
Both files
    points in units of a (z = 0); point data ``f_ext`` (3-vector, f*; use a Glyph filter for
    the pulling arrows) and ``vertex_pull``; field data ``TimeValue`` (t*), ``step``,
    ``phase``.

Arrays are written inline, base64-encoded little-endian binary with a UInt64 byte-count
header (the default), or as ASCII text (``encoding="ascii"``).
"""

from __future__ import annotations

import base64
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from t1taichi.errors import InputError
from t1taichi.frame import cell_areas

__all__ = ["write_vtp", "write_cells_vtp", "write_junctions_vtp", "write_pvd"]

_VTK_TYPES = {np.dtype(np.int8): "Int8", np.dtype(np.int32): "Int32",
              np.dtype(np.int64): "Int64", np.dtype(np.float64): "Float64"}
_ENCODINGS = ("binary", "ascii")


def _require(frame, *keys):
    missing = [k for k in keys if k not in frame]
    if missing:
        raise InputError(f"frame lacks {', '.join(missing)} needed for VTK export")


def _data_array(name, values, encoding, components=1):
    """One ``<DataArray>`` element as text."""
    values = np.ascontiguousarray(values)
    vtk_type = _VTK_TYPES[values.dtype]
    # NumberOfTuples is needed by field data (no piece count to take it from)
    head = (f'<DataArray type="{vtk_type}" Name={quoteattr(name)} '
            f'NumberOfComponents="{components}" NumberOfTuples="{values.size // components}" '
            f'format="{encoding}">')
    if encoding == "binary":
        raw = values.astype(values.dtype.newbyteorder("<"), copy=False).tobytes()
        body = base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode("ascii")
    elif values.dtype.kind == "f":
        body = " ".join(f"{v:.17g}" for v in values.ravel())
    else:
        body = " ".join(str(int(v)) for v in values.ravel())
    return f"{head}\n{body}\n</DataArray>"


def _points_xyz(x):
    x = np.asarray(x, dtype=np.float64).reshape(-1, 2)
    return np.column_stack([x, np.zeros(len(x))])


def _field_data(frame, encoding):
    parts = [_data_array("TimeValue", np.array([float(frame.get("t", 0.0))]), encoding)]
    if "step" in frame:
        parts.append(_data_array("step", np.array([int(frame["step"])], np.int64), encoding))
    if "phase" in frame:
        parts.append(_data_array("phase", np.array([int(frame["phase"])], np.int32), encoding))
    return "<FieldData>\n" + "\n".join(parts) + "\n</FieldData>"


def _point_data(frame, n_points, encoding):
    parts = []
    if "f_ext" in frame:
        parts.append(_data_array("f_ext", _points_xyz(frame["f_ext"]), encoding, 3))
    if "vertex_pull" in frame:
        pull = np.asarray(frame["vertex_pull"]).astype(np.int8).reshape(n_points)
        parts.append(_data_array("vertex_pull", pull, encoding))
    vectors = ' Vectors="f_ext"' if "f_ext" in frame else ""
    return f"<PointData{vectors}>\n" + "\n".join(parts) + "\n</PointData>"


def _write_polydata(path, frame, kind, connectivity, offsets, cell_arrays, encoding):
    """Write a complete PolyData file with either Polys or Lines; its pathlib.Path."""
    if encoding not in _ENCODINGS:
        raise InputError(f"encoding must be one of {_ENCODINGS}, not {encoding!r}")
    x = _points_xyz(frame["x"])
    n_cells = len(offsets)
    counts = {"Polys": 0, "Lines": 0}
    counts[kind] = n_cells
    cell_xml = "\n".join(_data_array(name, vals, encoding) for name, vals in cell_arrays)
    first = cell_arrays[0][0]
    text = "\n".join([
        '<?xml version="1.0"?>',
        '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
        'header_type="UInt64">',
        "<PolyData>",
        _field_data(frame, encoding),
        f'<Piece NumberOfPoints="{len(x)}" NumberOfVerts="0" '
        f'NumberOfLines="{counts["Lines"]}" NumberOfStrips="0" '
        f'NumberOfPolys="{counts["Polys"]}">',
        _point_data(frame, len(x), encoding),
        f'<CellData Scalars="{first}">',
        cell_xml,
        "</CellData>",
        "<Points>",
        _data_array("Points", x, encoding, 3),
        "</Points>",
        f"<{kind}>",
        _data_array("connectivity", np.asarray(connectivity, np.int64), encoding),
        _data_array("offsets", np.asarray(offsets, np.int64), encoding),
        f"</{kind}>",
        "</Piece>",
        "</PolyData>",
        "</VTKFile>",
        "",
    ])
    path = Path(path)
    path.write_text(text, encoding="ascii")
    return path


def write_cells_vtp(frame, path, encoding="binary"):
    """Write a frame's cells as VTK PolyData polygons.

    Parameters
    ----------
    frame : dict
        A frame (``x``, ``cell_offsets``, ``cell_vertices``, ``cell_type``, ``edge_cells``,
        ``myosin``; ``f_ext``, ``vertex_pull``, ``t``, ``step``, ``phase`` if present).
    path : str or path
        The ``.vtp`` file to write.
    encoding : {"binary", "ascii"}

    Returns
    -------
    pathlib.Path
    """
    from t1taichi.render.drawing import cell_m_act

    _require(frame, "x", "cell_offsets", "cell_vertices", "cell_type", "edge_cells", "myosin")
    offsets = np.asarray(frame["cell_offsets"], dtype=np.int64)
    arrays = [("cell_type", np.asarray(frame["cell_type"]).astype(np.int8)),
              ("m_act", cell_m_act(frame)),
              ("area", cell_areas(frame["x"], offsets, frame["cell_vertices"])),
              ("n_sides", np.diff(offsets).astype(np.int32))]
    return _write_polydata(path, frame, "Polys", frame["cell_vertices"], offsets[1:], arrays,
                           encoding)


def write_junctions_vtp(frame, path, encoding="binary"):
    """Write a frame's junctions as VTK PolyData lines.

    Parameters
    ----------
    frame : dict
        A frame (``x``, ``edge_vertices``, ``edge_cells``, ``myosin``, ``tension``, ``l0``;
        ``f_ext``, ``vertex_pull``, ``t``, ``step``, ``phase`` if present).
    path : str or path
        The ``.vtp`` file to write.
    encoding : {"binary", "ascii"}

    Returns
    -------
    pathlib.Path
    """
    from t1taichi.render.drawing import junction_myosin_mean

    _require(frame, "x", "edge_vertices", "edge_cells", "myosin", "tension", "l0")
    ev = np.asarray(frame["edge_vertices"], dtype=np.int64).reshape(-1, 2)
    ec = np.asarray(frame["edge_cells"]).astype(np.int32).reshape(-1, 2)
    m = np.asarray(frame["myosin"], dtype=np.float64).reshape(-1, 2)
    x = np.asarray(frame["x"], dtype=np.float64).reshape(-1, 2)
    d = x[ev[:, 1]] - x[ev[:, 0]]
    arrays = [("myosin_mean", junction_myosin_mean(frame)),
              ("myosin_1", m[:, 0].copy()), ("myosin_2", m[:, 1].copy()),
              ("tension", np.asarray(frame["tension"], dtype=np.float64)),
              ("l0", np.asarray(frame["l0"], dtype=np.float64)),
              ("length", np.hypot(d[:, 0], d[:, 1])),
              ("cell_1", ec[:, 0].copy()), ("cell_2", ec[:, 1].copy())]
    offsets = 2 * np.arange(1, len(ev) + 1, dtype=np.int64)
    return _write_polydata(path, frame, "Lines", ev.ravel(), offsets, arrays, encoding)


def _stem(path):
    path = Path(path)
    return path.with_suffix("") if path.suffix.lower() == ".vtp" else path


def write_vtp(frame, path, encoding="binary"):
    """Write one frame for ParaView: its cells and its junctions, in two ``.vtp`` files.

    Parameters
    ----------
    frame : dict
        A frame as returned by ``snapshot()`` or the HDF5 reader.
    path : str or path
        ``out/frame.vtp`` (or the stem ``out/frame``) writes ``out/frame_cells.vtp`` and
        ``out/frame_junctions.vtp``.  The directory must exist.
    encoding : {"binary", "ascii"}
        Inline base64 binary (compact, exact) or ASCII text.

    Returns
    -------
    (pathlib.Path, pathlib.Path)
        The cells file and the junctions file.

    Examples
    --------
    >>> from t1taichi.io.vtk import write_vtp
    >>> cells, junctions = write_vtp(frame, "out/t100.vtp")      # doctest: +SKIP
    """
    _require(frame, "x", "cell_offsets", "cell_vertices", "cell_type", "edge_vertices",
             "edge_cells", "myosin", "tension", "l0")  # before writing either file
    stem = _stem(path)
    cells = write_cells_vtp(frame, stem.with_name(stem.name + "_cells.vtp"), encoding)
    junctions = write_junctions_vtp(frame, stem.with_name(stem.name + "_junctions.vtp"),
                                    encoding)
    return cells, junctions


def _write_collection(path, entries):
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "<Collection>"]
    for t, name in entries:
        lines.append(f'<DataSet timestep="{t:.17g}" group="" part="0" file={quoteattr(name)}/>')
    lines += ["</Collection>", "</VTKFile>", ""]
    path.write_text("\n".join(lines), encoding="utf-8")


def write_pvd(frames, directory, stem="frame", encoding="binary"):
    """Write frames as two ParaView time series (cells, junctions).

    Frame ``i`` goes to ``<directory>/<stem>_<iiiii>_cells.vtp`` and ``..._junctions.vtp``
    (see :func:`write_vtp`); ``<stem>_cells.pvd`` and ``<stem>_junctions.pvd`` list them with
    the frame times t* as time steps, by relative file name (the directory can be moved).

    Parameters
    ----------
    frames : iterable of dict
    directory : str or path
        Made if missing.
    stem : str
    encoding : {"binary", "ascii"}

    Returns
    -------
    (pathlib.Path, pathlib.Path)
        The cells ``.pvd`` and the junctions ``.pvd``.

    Examples
    --------
    >>> from t1taichi.io.vtk import write_pvd
    >>> write_pvd(frames, "paraview", stem="run")    # doctest: +SKIP
    (PosixPath('paraview/run_cells.pvd'), PosixPath('paraview/run_junctions.pvd'))
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    cells, junctions = [], []
    for i, frame in enumerate(frames):
        c, j = write_vtp(frame, directory / f"{stem}_{i:05d}.vtp", encoding)
        t = float(frame.get("t", i))
        cells.append((t, c.name))
        junctions.append((t, j.name))
    cells_pvd = directory / f"{stem}_cells.pvd"
    junctions_pvd = directory / f"{stem}_junctions.pvd"
    _write_collection(cells_pvd, cells)
    _write_collection(junctions_pvd, junctions)
    return cells_pvd, junctions_pvd
