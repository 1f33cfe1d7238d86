"""ParaView export: .vtp files read back with the right counts and arrays; .pvd time series.

Files are parsed back with ``xml.etree`` (always) and read with VTK's own
``vtkXMLPolyDataReader`` where the ``vtk`` package is installed (meshio cannot read .vtp).
"""

import base64
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from t1taichi.errors import InputError
from t1taichi.io.vtk import write_pvd, write_vtp

SIDE = float(np.sqrt(2.0 / (3.0 * np.sqrt(3.0))))  # unit-area hexagon
DTYPES = {"Int8": np.int8, "Int32": np.int32, "Int64": np.int64, "Float64": np.float64}


def honeycomb(nx, ny):
    """A frame of nx × ny flat-topped unit-area hexagons; cell c has type c % 3 and myosin
    (c + 1) / 10 on each of its sides."""
    index, x, cells = {}, [], []
    for i in range(nx):
        for j in range(ny):
            cx, cy = 1.5 * SIDE * i, np.sqrt(3.0) * SIDE * (j + 0.5 * (i % 2))
            ids = []
            for k in range(6):
                p = (cx + SIDE * np.cos(np.pi * k / 3), cy + SIDE * np.sin(np.pi * k / 3))
                key = (round(p[0], 6), round(p[1], 6))
                if key not in index:
                    index[key] = len(x)
                    x.append(p)
                ids.append(index[key])
            cells.append(ids)
    edges = {}
    for c, ids in enumerate(cells):
        for k in range(6):
            a, b = ids[k], ids[(k + 1) % 6]
            e = edges.setdefault((min(a, b), max(a, b)), [a, b, -1, -1])
            e[2 if (a, b) == (e[0], e[1]) else 3] = c
    ev = np.array([e[:2] for e in edges.values()], np.int32)
    ec = np.array([e[2:] for e in edges.values()], np.int32)
    n_cells, n_vertices = len(cells), len(x)
    value = (np.arange(n_cells) + 1) / 10.0
    f_ext = np.zeros((n_vertices, 2))
    f_ext[0] = (0.1, -0.05)
    return dict(x=np.array(x), f_ext=f_ext,
                vertex_pull=(np.arange(n_vertices) == 0).astype(np.int8),
                cell_offsets=np.arange(0, 6 * n_cells + 1, 6, dtype=np.int64),
                cell_vertices=np.array(cells, np.int32).ravel(),
                cell_type=(np.arange(n_cells) % 3).astype(np.int8), edge_vertices=ev,
                edge_cells=ec, l0=np.full(len(ev), 0.5),
                myosin=np.where(ec >= 0, value[np.maximum(ec, 0)], 0.0),
                tension=np.linspace(-0.2, 0.8, len(ev)), t=2.5, step=250, phase=2)


def read_back(path):
    """Counts and arrays of a .vtp file, parsed with xml.etree."""
    root = ET.parse(path).getroot()
    assert root.get("type") == "PolyData" and root.get("header_type") == "UInt64"

    def decode(el):
        dtype = DTYPES[el.get("type")]
        text = el.text.strip()
        if el.get("format") == "ascii":
            values = np.array(text.split(), dtype=dtype)
        else:
            raw = base64.b64decode(text)
            assert np.frombuffer(raw[:8], "<u8")[0] == len(raw) - 8
            values = np.frombuffer(raw[8:], dtype=np.dtype(dtype).newbyteorder("<"))
        n = int(el.get("NumberOfComponents", 1))
        assert values.size == int(el.get("NumberOfTuples")) * n
        return values.reshape(-1, n) if n > 1 else values

    piece = root.find("PolyData/Piece")
    out = {k: int(piece.get(k)) for k in ("NumberOfPoints", "NumberOfPolys", "NumberOfLines")}
    for section in ("PointData", "CellData", "Points", "Polys", "Lines"):
        for el in piece.findall(f"{section}/DataArray"):
            out[f"{section}/{el.get('Name')}"] = decode(el)
    for el in root.findall("PolyData/FieldData/DataArray"):
        out[f"FieldData/{el.get('Name')}"] = decode(el)
    return out


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_vtp_counts_and_arrays(tmp_path, encoding):
    frame = honeycomb(4, 3)
    cells_path, junctions_path = write_vtp(frame, tmp_path / "f.vtp", encoding=encoding)
    assert cells_path.name == "f_cells.vtp" and junctions_path.name == "f_junctions.vtp"
    n_cells, n_edges, n_vertices = 12, len(frame["edge_vertices"]), len(frame["x"])

    c = read_back(cells_path)
    assert (c["NumberOfPoints"], c["NumberOfPolys"], c["NumberOfLines"]) == (n_vertices,
                                                                              n_cells, 0)
    np.testing.assert_array_equal(c["Polys/connectivity"], frame["cell_vertices"])
    np.testing.assert_array_equal(c["Polys/offsets"], frame["cell_offsets"][1:])
    np.testing.assert_array_equal(c["Points/Points"][:, :2], frame["x"])
    np.testing.assert_array_equal(c["Points/Points"][:, 2], 0.0)
    np.testing.assert_array_equal(c["CellData/cell_type"], frame["cell_type"])
    np.testing.assert_allclose(c["CellData/area"], 1.0, rtol=1e-6)
    np.testing.assert_allclose(c["CellData/m_act"], 6 * (np.arange(n_cells) + 1) / 10.0)
    np.testing.assert_array_equal(c["CellData/n_sides"], 6)
    np.testing.assert_array_equal(c["PointData/f_ext"][0], [0.1, -0.05, 0.0])
    np.testing.assert_array_equal(c["PointData/vertex_pull"], frame["vertex_pull"])
    assert c["FieldData/TimeValue"][0] == 2.5
    assert c["FieldData/step"][0] == 250 and c["FieldData/phase"][0] == 2

    j = read_back(junctions_path)
    assert (j["NumberOfPoints"], j["NumberOfPolys"], j["NumberOfLines"]) == (n_vertices, 0,
                                                                              n_edges)
    np.testing.assert_array_equal(j["Lines/connectivity"], frame["edge_vertices"].ravel())
    np.testing.assert_array_equal(j["Lines/offsets"], 2 * np.arange(1, n_edges + 1))
    np.testing.assert_array_equal(j["CellData/myosin_1"], frame["myosin"][:, 0])
    np.testing.assert_array_equal(j["CellData/myosin_2"], frame["myosin"][:, 1])
    np.testing.assert_array_equal(j["CellData/tension"], frame["tension"])
    np.testing.assert_array_equal(j["CellData/l0"], 0.5)
    np.testing.assert_allclose(j["CellData/length"], SIDE, rtol=1e-6)
    # the mean is over the sides that face a cell: a boundary junction keeps its one side
    ec = frame["edge_cells"]
    boundary = (ec < 0).any(axis=1)
    assert boundary.any()
    np.testing.assert_allclose(j["CellData/myosin_mean"][boundary],
                               frame["myosin"][boundary].max(axis=1))
    np.testing.assert_allclose(j["CellData/myosin_mean"][~boundary],
                               frame["myosin"][~boundary].mean(axis=1))
    np.testing.assert_array_equal(j["CellData/cell_1"], ec[:, 0])


def test_pvd_time_series(tmp_path):
    frames = [honeycomb(4, 3), dict(honeycomb(2, 2), t=3.75), dict(honeycomb(3, 2), t=5.0)]
    cells_pvd, junctions_pvd = write_pvd(frames, tmp_path / "pv", stem="run")
    assert cells_pvd.name == "run_cells.pvd" and junctions_pvd.name == "run_junctions.pvd"
    for pvd, kind, key in ((cells_pvd, "cells", "NumberOfPolys"),
                           (junctions_pvd, "junctions", "NumberOfLines")):
        root = ET.parse(pvd).getroot()
        assert root.get("type") == "Collection"
        sets = root.findall("Collection/DataSet")
        assert [float(s.get("timestep")) for s in sets] == [2.5, 3.75, 5.0]
        files = [s.get("file") for s in sets]
        assert files == [f"run_{i:05d}_{kind}.vtp" for i in range(3)]
        counts = [read_back(pvd.parent / f)[key] for f in files]
        expected = [len(f["cell_type"] if kind == "cells" else f["edge_vertices"])
                    for f in frames]
        assert counts == expected


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_vtk_reads_the_files(tmp_path, encoding):
    vtk = pytest.importorskip("vtk")
    from vtk.util.numpy_support import vtk_to_numpy

    frame = honeycomb(4, 3)
    cells_path, junctions_path = write_vtp(frame, tmp_path / "f", encoding=encoding)

    def read(path):
        reader = vtk.vtkXMLPolyDataReader()
        reader.SetFileName(str(path))
        reader.Update()
        assert reader.GetErrorCode() == 0
        return reader.GetOutput()

    cells = read(cells_path)
    assert cells.GetNumberOfPoints() == len(frame["x"])
    assert cells.GetNumberOfPolys() == 12 and cells.GetNumberOfLines() == 0
    cd = cells.GetCellData()
    assert sorted(cd.GetArrayName(i) for i in range(cd.GetNumberOfArrays())) == [
        "area", "cell_type", "m_act", "n_sides"]
    np.testing.assert_array_equal(vtk_to_numpy(cd.GetArray("cell_type")), frame["cell_type"])
    np.testing.assert_allclose(vtk_to_numpy(cd.GetArray("area")), 1.0, rtol=1e-6)
    np.testing.assert_array_equal(vtk_to_numpy(cells.GetPoints().GetData())[:, :2], frame["x"])
    poly = cells.GetCell(5)
    assert [poly.GetPointId(k) for k in range(poly.GetNumberOfPoints())] == list(
        frame["cell_vertices"][30:36])
    assert vtk_to_numpy(cells.GetFieldData().GetArray("TimeValue"))[0] == 2.5

    junctions = read(junctions_path)
    assert junctions.GetNumberOfLines() == len(frame["edge_vertices"])
    jd = junctions.GetCellData()
    for name in ("myosin_1", "myosin_2", "myosin_mean", "tension", "l0", "length"):
        assert jd.GetArray(name).GetNumberOfTuples() == len(frame["edge_vertices"])
    np.testing.assert_array_equal(vtk_to_numpy(jd.GetArray("tension")), frame["tension"])
    f_ext = vtk_to_numpy(junctions.GetPointData().GetArray("f_ext"))
    np.testing.assert_array_equal(f_ext[:, :2], frame["f_ext"])


def test_bad_input(tmp_path):
    frame = honeycomb(2, 2)
    del frame["tension"]
    with pytest.raises(InputError, match="tension"):
        write_vtp(frame, tmp_path / "f.vtp")
    with pytest.raises(InputError, match="encoding"):
        write_vtp(honeycomb(2, 2), tmp_path / "g.vtp", encoding="base85")
