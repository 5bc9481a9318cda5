"""fmu/examples/crosstool.py, the table behind the report's cross-tool section: on 2 s of Case I
every importer run is tied to its reference bit for bit, and a tie that does not hold is
reported as different, with the script's exit status 1."""

import csv
import json
import math

import pytest

import crosstool
from fmu_common import fmu_path, rust_dock

DURATION = "2"


@pytest.fixture(scope="module")
def rust_csv(tmp_path_factory):
    fmu_path("etqmpc"), fmu_path("uuv_plant")
    d = tmp_path_factory.mktemp("rust")
    (d / "case1.toml").write_text(f"case = 1\nduration = {DURATION}\n")
    rust_dock(d, "--config", str(d / "case1.toml"))
    return d / "etqmpc.csv"


def test_every_importer_run_is_tied_bit_for_bit(rust_csv, tmp_path):
    assert crosstool.main(["--duration", DURATION, "--rust-csv", str(rust_csv), "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "crosstool.json").read_text())
    assert len(doc["runs"]) == 8 and len(doc["ties"]) == 6
    for t in doc["ties"].values():
        assert t["bit_identical"] and t["max_state_diff"] == 0.0 and t["max_thrust_diff_N"] == 0.0, t
        if t["reference"] in doc["runs"]:
            assert doc["runs"][t["run"]]["solves"] == doc["runs"][t["reference"]]["solves"]


def test_a_tie_that_does_not_hold_is_reported(rust_csv, tmp_path):
    # One thrust of the Rust run moved by one ulp: the Gauss-Seidel tie must say so.
    rows = list(csv.reader(rust_csv.open()))
    col = rows[0].index("u3")
    rows[101][col] = repr(math.nextafter(float(rows[101][col]), math.inf))
    bad = tmp_path / "etqmpc.csv"
    with bad.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    assert crosstool.main(["--duration", DURATION, "--rust-csv", str(bad), "--out", str(tmp_path)]) == 1
    ties = json.loads((tmp_path / "crosstool.json").read_text())["ties"]
    rust = ties.pop("fmpy_gauss_seidel=rust")
    assert not rust["bit_identical"] and rust["max_state_diff"] == 0.0 and 0.0 < rust["max_thrust_diff_N"] < 1e-9
    assert all(t["bit_identical"] for t in ties.values())


@pytest.mark.parametrize("bad, names", [
    (["--fmu-dir", "/nope"], ["argument --fmu-dir", "/nope/etqmpc.fmu"]),
    (["--ssp", "/nope.ssp"], ["argument --ssp", "/nope.ssp"]),
    (["--rust-csv", "/nope.csv"], ["argument --rust-csv", "/nope.csv"]),
    (["--rust-csv", "NO_X"], ["argument --rust-csv", "no column x"]),
    (["--out", "/dev/null/x"], ["--out /dev/null/x", "/dev/null is a file"]),
])
def test_a_bad_input_or_out_is_named_before_the_runs(tmp_path, run_main, monkeypatch, bad, names):
    monkeypatch.setattr(crosstool, "runs", lambda *a: pytest.fail("ran before checking the inputs"))
    no_x = tmp_path / "no_x.csv"
    no_x.write_text("t,y\n0,1\n")
    bad = [str(no_x) if v == "NO_X" else v for v in bad]
    code, err = run_main(crosstool.main, ["--out", str(tmp_path / "out"), *bad])
    assert code == 2 and "Traceback" not in err, err
    for name in names:
        assert name in err, err
