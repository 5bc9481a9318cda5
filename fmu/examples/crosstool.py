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
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ecos_closed_loop  # noqa: E402
import fmpy_closed_loop  # noqa: E402
import libcosim_closed_loop  # noqa: E402
import ssp_closed_loop  # noqa: E402
from fmpy_closed_loop import DEFAULT_FMU_DIR  # noqa: E402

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


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, type=Path, help="folder for crosstool.json")
    p.add_argument("--fmu-dir", default=str(DEFAULT_FMU_DIR))
    p.add_argument("--ssp", default=str(ssp_closed_loop.DEFAULT_SSP))
    p.add_argument("--rust-csv", type=Path, default=None,
                   help="an `etqmpc dock --case 1` CSV (ETQMPC) to tie the Gauss-Seidel run to")
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds (default 20)")
    a = p.parse_args(argv)
    if not 0.01 <= a.duration <= 600.0:
        p.error(f"--duration: needs a number in [0.01, 600] s, got {a.duration}")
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
            **tie(results["fmpy_gauss_seidel"], fmpy_closed_loop.read_rust_csv(a.rust_csv, steps),
                  "the in-process order of `etqmpc dock`")}
    a.out.mkdir(parents=True, exist_ok=True)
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
