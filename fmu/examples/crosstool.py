"""Case I of the two FMUs in every importer we test, and the bit-for-bit ties between the runs.

    .venv/bin/python fmu/examples/crosstool.py --out results/fmu [--fmu-dir target/fmu]
        [--ssp target/fmu/docking.ssp] [--rust-csv results/case1/etqmpc.csv] [--duration 20]

The runs: fmpy in Gauss-Seidel order (the in-process order of `etqmpc dock`), fmpy in Jacobi
order on an exact 0.01 s clock and on libcosim's integer-nanosecond clock, libcosim and ecos
wired by hand, and the SSP package in fmpy, libcosim and ecos. The ties are exact equality of
the state and thrust sequences: fmpy Gauss-Seidel against the Rust run's CSV (when given),
libcosim against fmpy Jacobi on its clock, ecos against fmpy Jacobi on the exact clock, and
each SSP run against the same tool's hand-wired run. A tie that fails is reported with its
largest differences, not hidden. `make demo` writes crosstool.json for the report's
cross-tool section; the exit status is 1 if a tie fails.
"""

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np
from plant_mujoco.checks import prepare_output
from plant_mujoco.trajectory import numeric_rows

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ecos_closed_loop  # noqa: E402
import fmpy_closed_loop  # noqa: E402
import libcosim_closed_loop  # noqa: E402
import ssp_closed_loop  # noqa: E402
from fmpy_closed_loop import DEFAULT_FMU_DIR, STATE, Result, argument, fmu_paths  # noqa: E402

CASE = 1


def runs(fmu_dir, ssp, duration):
    """Each run's name, tool, order and how to run it (a function of nothing, giving a Result)."""
    fmpy = fmpy_closed_loop.run
    return [
        ("fmpy_gauss_seidel", "fmpy", "Gauss-Seidel, exact 0.01 s",
         lambda: fmpy(fmu_dir, case=CASE, duration=duration)),
        ("fmpy_jacobi", "fmpy", "Jacobi, exact 0.01 s",
         lambda: fmpy(fmu_dir, case=CASE, duration=duration, jacobi=True, moving_dock=False)),
        ("fmpy_jacobi_ns", "fmpy", "Jacobi, integer-ns clock",
         lambda: fmpy(fmu_dir, case=CASE, duration=duration, jacobi=True, moving_dock=False, ns_clock=True)),
        ("libcosim", "libcosim", "Jacobi, integer-ns clock",
         lambda: libcosim_closed_loop.run(fmu_dir, case=CASE, duration=duration)),
        ("ecos", "ecos", "Jacobi, exact 0.01 s steps",
         lambda: ecos_closed_loop.run(fmu_dir, case=CASE, duration=duration)),
        ("ssp_fmpy", "fmpy (SSP)", "Jacobi, exact 0.01 s",
         lambda: ssp_closed_loop.run_fmpy(ssp, case=CASE, duration=duration)),
        ("ssp_libcosim", "libcosim (SSP)", "Jacobi, integer-ns clock",
         lambda: ssp_closed_loop.run_libcosim(ssp, case=CASE, duration=duration)),
        ("ssp_ecos", "ecos (SSP)", "Jacobi, exact 0.01 s steps",
         lambda: ssp_closed_loop.run_ecos(ssp, case=CASE, duration=duration)),
    ]


# (run, reference run, why the two must be the same run)
TIES = [
    ("libcosim", "fmpy_jacobi_ns", "the same order on the same clock"),
    ("ecos", "fmpy_jacobi", "ecos steps every FMU by exactly 0.01 s"),
    ("ssp_fmpy", "fmpy_jacobi", "the package's connections are the hand-wired ones"),
    ("ssp_libcosim", "libcosim", "the package's connections are the hand-wired ones"),
    ("ssp_ecos", "ecos", "the package's connections are the hand-wired ones"),
]


def tie(a, b, why):
    """Whether Results `a` and `b` are the same run bit for bit, and their largest differences."""
    same_shape = a.x.shape == b.x.shape and a.thrust.shape == b.thrust.shape
    dx = float(np.abs(a.x - b.x).max()) if same_shape else float("inf")
    du = float(np.abs(a.thrust - b.thrust).max()) if same_shape else float("inf")
    return {"bit_identical": same_shape and dx == 0.0 and du == 0.0,
            "max_state_diff": dx, "max_thrust_diff_N": du, "why": why}


def read_rust_csv(path, steps=None):
    """The first `steps` rows (all by default) of an `etqmpc dock` CSV (t, x..r, ..., u1..u6)
    as a Result: the state and the thrust per row (x_end the last row's state). Rust writes
    the shortest decimal that reads back to the same double, so the values are exact. A file
    that is not such a CSV raises ValueError naming the file (and line and column)."""
    u_names = [f"u{i}" for i in range(1, 7)]
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, [])
        missing = [n for n in ["t", *STATE, *u_names] if n not in header]
        if missing:
            raise ValueError(f"{path}: not an `etqmpc dock` CSV: no column {', '.join(missing)}")
        data = numeric_rows(path, reader, header, finite=False)[:steps]
    x = data[:, [header.index(n) for n in STATE]]
    u = data[:, [header.index(n) for n in u_names]]
    return Result(data[:, header.index("t")], x, u, x[-1], 0.0)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, type=Path, help="folder for crosstool.json")
    # Every input is checked here and --out below, before the runs: a mistake found when
    # the results are compared or written would lose them.
    p.add_argument("--fmu-dir", type=argument(fmu_paths), default=str(DEFAULT_FMU_DIR))
    p.add_argument("--ssp", type=argument(ssp_closed_loop.check_ssp), default=str(ssp_closed_loop.DEFAULT_SSP))
    p.add_argument("--rust-csv", type=argument(read_rust_csv), default=None,
                   help="an `etqmpc dock --case 1` CSV (ETQMPC) to tie the Gauss-Seidel run to")
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds (default 20)")
    a = p.parse_args(argv)
    if not 0.01 <= a.duration <= 600.0:
        p.error(f"--duration: needs a number in [0.01, 600] s, got {a.duration}")
    try:
        prepare_output(a.out, "--out", folder=True)
    except ValueError as e:
        p.error(str(e))
    results, table = {}, {}
    for name, tool, order, go in runs(a.fmu_dir, a.ssp, a.duration):
        t0 = time.perf_counter()
        r = go()
        results[name] = r
        table[name] = {"tool": tool, "order": order, "solves": int(r.counters["solves"]),
                       "final_docking_error_m": r.docking_error(), "wall_s": time.perf_counter() - t0}
    ties = {f"{run}={ref}": {"run": run, "reference": ref, **tie(results[run], results[ref], why)}
            for run, ref, why in TIES}
    if a.rust_csv is not None:
        steps = len(results["fmpy_gauss_seidel"].t)
        ties["fmpy_gauss_seidel=rust"] = {
            "run": "fmpy_gauss_seidel", "reference": str(a.rust_csv),
            **tie(results["fmpy_gauss_seidel"], read_rust_csv(a.rust_csv, steps),
                  "the in-process order of `etqmpc dock`")}
    doc = {"case": CASE, "duration_s": a.duration, "runs": table, "ties": ties}
    (a.out / "crosstool.json").write_text(json.dumps(doc, indent=2) + "\n")
    for name, row in table.items():
        print(f"{name:18s} {row['order']:27s} {row['solves']:5d} solves, final docking error "
              f"{100 * row['final_docking_error_m']:.2f} cm")
    for key, t in ties.items():
        verdict = "bit for bit" if t["bit_identical"] else (
            f"DIFFERENT: max |dx| {t['max_state_diff']:.3g}, max |du| {t['max_thrust_diff_N']:.3g} N")
        print(f"{key:30s} {verdict}")
    print(f"wrote {a.out / 'crosstool.json'}")
    return 0 if all(t["bit_identical"] for t in ties.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
