"""README's "Results" section is this build's: its Case I and II tables, the computing
improvement, the trigger-level line and the design study's sentence are re-measured with the
release CLI (the runs are deterministic) and each printed figure must be the measured one
rounded as printed. A
solver change that moves the runs without the README's figures fails here."""

import json
import re
import subprocess

import pytest

from fmu_common import ETQMPC_CLI
from readme import number, rounds_to, section

SIGMAS = "0.001,0.002,0.006,0.01,0.02"


def _section():
    return section("Results (`make demo`, this machine)")


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    assert ETQMPC_CLI.is_file(), f"{ETQMPC_CLI} is missing: run `make build` (make test does)"
    out = tmp_path_factory.mktemp("results")
    runs = {}
    for case in (1, 2):
        d = out / f"case{case}"
        subprocess.run([str(ETQMPC_CLI), "dock", "--case", str(case), "--controller", "all", "--out", str(d)],
                       check=True, capture_output=True)
        runs[case] = json.loads((d / "summary.json").read_text())
    d = out / "sweep1"
    subprocess.run([str(ETQMPC_CLI), "sweep", "--case", "1", "--sigma", SIGMAS, "--out", str(d)],
                   check=True, capture_output=True)
    return runs, json.loads((d / "sweep.json").read_text())


def _tables(text):
    """{case: {controller: [cells]}} of the "| Case I | solves | ..." tables."""
    tables = {}
    for block in re.findall(r"\| Case (I+) \| solves \|[^\n]*\n\|[-|]+\n((?:\|[^\n]*\n)+)", text):
        case = len(block[0])
        rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in block[1].splitlines()]
        tables[case] = {r[0]: r[1:] for r in rows}
    return tables


def test_case_tables_are_this_builds_runs(measured):
    runs, _ = measured
    tables = _tables(_section())
    assert set(tables) == {1, 2} and all(len(t) >= 3 for t in tables.values()), tables
    for case, rows in tables.items():
        for name, (solves, mse, pos_err, vel_err, failures) in rows.items():
            m = runs[case]["controllers"][name]
            where = f"README Results, Case {case}, {name}"
            if solves == "-":
                assert m["solves"] == 0, where
            else:
                assert int(number(solves)) == m["solves"], (where, solves, m["solves"])
                paper = re.search(r"paper (\d+)", solves)
                if paper:
                    assert int(paper.group(1)) == runs[case]["paper"][name]["solves"], where
            assert rounds_to(number(mse), m["mse_position_mean"]), (where, mse, m["mse_position_mean"])
            assert pos_err.split()[1] == "mm", where
            assert rounds_to(number(pos_err), 1e3 * m["final_position_error"]), \
                (where, pos_err, m["final_position_error"])
            assert vel_err == "0" or vel_err.endswith("cm/s"), where
            assert rounds_to(number(vel_err), 1e2 * m["final_velocity_error"]), \
                (where, vel_err, m["final_velocity_error"])
            assert failures == "-" or int(failures) == m["solver_failures"], where


def test_computing_improvement_is_this_builds(measured):
    runs, _ = measured
    m = re.search(r"Case I (\d+) % \(paper (\d+) %\), Case II\s+(\d+) % \(paper (\d+) %\)",
                  _section())
    assert m, "README Results: the computing-improvement sentence is missing"
    for case, ours, theirs in ((1, m.group(1), m.group(2)), (2, m.group(3), m.group(4))):
        c, paper = runs[case]["controllers"], runs[case]["paper"]
        assert round(100 * (c["mpc"]["solves"] / c["etqmpc"]["solves"] - 1)) == int(ours), case
        assert round(100 * (2000 / paper["etqmpc"]["solves"] - 1)) == int(theirs), case


def test_trigger_level_line_is_this_builds_sweep(measured):
    _, sweep = measured
    text = " ".join(_section().split())
    m = re.search(r"sigma ([0-9. /]+) gives ([0-9 /]+) solves at position MSE ([0-9e. /-]+?)\.(?:\s|$)", text)
    assert m, "README Results: the trigger-level sentence is missing"
    sigmas = [float(s) for s in m.group(1).split("/")]
    assert sigmas == [float(s) for s in SIGMAS.split(",")]
    rows = {r["sigma"]: r for r in sweep["rows"]}
    for sigma, solves, mse in zip(sigmas, m.group(2).split("/"), m.group(3).split("/")):
        r = rows[sigma]
        assert int(solves) == r["solves"], (sigma, solves, r["solves"])
        assert rounds_to(mse.strip(), r["mse_position_mean"]), (sigma, mse, r["mse_position_mean"])


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("study1")
    subprocess.run([str(ETQMPC_CLI), "study", "--case", "1", "--out", str(d)], check=True, capture_output=True)
    rows = json.loads((d / "study.json").read_text())["rows"]
    return {(r["variant"], r["controller"]): r["metrics"] for r in rows}


def test_design_study_sentence_is_this_builds_study(study):
    text = " ".join(_section().split())
    m = re.search(r"\(`dock_relative`\) docks to ([0-9.]+) mm with (\d+) solves, quantizing the tracking "
                  r"error to ([0-9.]+) mm with (\d+) solves, against ([0-9.]+) mm / (\d+) in the paper's "
                  r"absolute frame\. .*? total variation by (\d+) % \(([0-9.e]+) to ([0-9.e]+) N\); position "
                  r"MSE ([0-9.e-]+) \(from ([0-9.e-]+)\), velocity MSE ([0-9.e-]+) \(from ([0-9.e-]+)\)\. "
                  r"The paper's literal trigger norm W = P fires at (\d+) of 2000 ticks \(W = I: (\d+)\)", text)
    assert m, "README Results: the design-study sentence does not read as expected"
    g = m.groups()
    rel, err, ab = (study[v, "etqmpc"] for v in ("frame=dock_relative", "frame=error", "frame=absolute"))
    rate, wp = study["rate_weight S=1e-3", "etqmpc"], study["trigger_weight W=P", "etqmpc"]
    tv0, tv1 = ab["thrust_total_variation"], rate["thrust_total_variation"]
    figures = [(g[0], 1e3 * rel["final_position_error"]), (g[2], 1e3 * err["final_position_error"]),
               (g[4], 1e3 * ab["final_position_error"]), (g[6], 100 * (1 - tv1 / tv0)), (g[7], tv0), (g[8], tv1),
               (g[9], rate["mse_position_mean"]), (g[10], ab["mse_position_mean"]),
               (g[11], rate["mse_velocity_mean"]), (g[12], ab["mse_velocity_mean"])]
    for printed, value in figures:
        assert rounds_to(printed, value), (printed, value)
    solves = [(g[1], rel), (g[3], err), (g[5], ab), (g[13], wp), (g[14], ab)]
    assert [int(p) for p, _ in solves] == [r["solves"] for _, r in solves]


@pytest.mark.parametrize("printed, value, ok", [
    ("7.3", 7.2992, True), ("7.3", 7.36, False), ("1.15e-5", 1.1547e-5, True), ("1.16e-5", 1.1547e-5, False),
    ("0", 6.7e-10, True), ("0", 0.02, False), ("80", 80.41, True), ("6.6e-5", 6.573e-5, True),
])
def test_rounds_to(printed, value, ok):
    assert rounds_to(printed, value) is ok
