"""``t1taichi.sweep.table``: cells written and read back."""

import math

from t1taichi.sweep.table import cell_float, cell_truth, read_table, write_csv


def test_write_csv_cells_and_read_back(tmp_path):
    rows = [{"a": 1.5, "b": None, "c": math.nan, "d": [1, 2], "e": True},
            {"a": 2, "b": "x", "c": 0.1, "d": {"k": 1}, "e": False}]
    path = write_csv(rows, tmp_path / "new" / "t.csv")
    assert path.read_text() == ('a,b,c,d,e\n1.5,,,"[1, 2]",True\n2,x,0.1,"{""k"": 1}",False\n')
    back = read_table(path)
    assert [cell_float(r["a"]) for r in back] == [1.5, 2.0]
    assert math.isnan(cell_float(back[0]["c"])) and math.isnan(cell_float("junk"))
    assert [cell_truth(r["e"]) for r in back] == [True, False] and cell_truth("") is None
    assert not list(tmp_path.glob("new/*.tmp"))
    write_csv([], tmp_path / "empty.csv", columns=["a", "b"])
    assert (tmp_path / "empty.csv").read_text() == "a,b\n"
