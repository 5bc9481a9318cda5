"""Sweep of the acados solver options a user tuning for speed would try (issue #6 audit),
on the bench's own replay and accuracy measure; its table chose `peer_acados.TUNED`.

For each horizon (default N = 5 and 100) and mode (SQP, SQP_RTI), every combination of
- hpipm_mode BALANCE (acados' default), SPEED_ABS, SPEED,
- qp_solver_warm_start 0 (default), 1 (warm), 2 (hot),
- nlp_solver_warm_start_first_qp off (default) / on,
- qp_solver_cond_N N (default: no condensing), 5, 10, 20 (N >= 20 only),
and at N < 20 FULL_CONDENSING_QPOASES (warm start 0 / 1, first QP off / on). hpipm_mode
and the QP solver are compiled into the generated code (one build each); the rest are set
at run time on their own solver instance (`options_set`, `update_qp_solver_cond_N`, the
template API's own means of studying them without a new build). Every configuration
replays the bench's whole replay (220 solves, 20 not counted), warm-started from its own
previous solution shifted, in blocks of 20 solves interleaved over all configurations in
a rotated order (one process, so a change of the machine's load moves them alike).
Scored as the bench scores (`harness.score`: time_tot median / p99, SQP iterations,
u0_err and cost_rel_err against the reference).

A setting is accurate when it fails no solve (SQP: converged; RTI: QP status 0) and its
u0_err and cost_rel_err (max over the counted solves) are at most ACCURACY_FACTOR times
the default configuration's in the same run (or at most 1e-7 / 1e-9 above it, where the
default's is far below those; see `accurate`). The fastest accurate setting (lowest
median) is reported per mode and horizon. `--only LABEL...` restricts the sweep to those
settings (and the default), `--passes P` replays each P times (cold each time; timings:
the median of the passes' figures, accuracy: the worst pass's).

The whole sweep takes 15-45 min here, most of it SPEED_ABS SQP at N = 100, which runs into
its 50 iterations on every solve.

Usage (the acados venv, as `make bench-acados-sweep` runs it):
    ACADOS_SOURCE_DIR=bench/.acados-root LD_LIBRARY_PATH=bench/.acados-root/lib \\
    bench/.venv-acados/bin/python bench/acados_settings_sweep.py --bin target/release/etqmpc-bench \\
        [--out target/bench/acados_sweep] [--horizons 5 100] [--modes sqp rti]
Writes OUT/sweep.json and prints the table.
"""

import argparse
import itertools
import json
import os
import sys
import time

import worker  # noqa: F401  (first: moves stdout aside, as in the bench's workers)

import numpy as np  # noqa: E402

import harness  # noqa: E402
import ocp as O  # noqa: E402
import peer_acados as PA  # noqa: E402

OUT = worker.PROTOCOL  # the real stdout
ACCURACY_FACTOR = 1.5


def configs(n, only=None):
    """The settings tried at horizon n (the first is the default configuration); `only`:
    those of these labels (and the default)."""
    conds = [None] if n < 20 else [None, 5, 10, 20]
    out = []
    for hm, ws, first, c in itertools.product(("BALANCE", "SPEED_ABS", "SPEED"), (0, 1, 2),
                                              (False, True), conds):
        out.append(dict(PA.DEFAULT_SETTINGS, hpipm_mode=hm, qp_solver_warm_start=ws,
                        nlp_solver_warm_start_first_qp=first, qp_solver_cond_N=c))
    if n < 20:
        for ws, first in itertools.product((0, 1), (False, True)):
            out.append(dict(PA.DEFAULT_SETTINGS, qp_solver="FULL_CONDENSING_QPOASES",
                            qp_solver_warm_start=ws, nlp_solver_warm_start_first_qp=first))
    if only:
        out = [s for s in out if label(s) in only or label(s) == "default"]
    return out


def label(s):
    return PA.settings_tag(s) or "default"


class Instance:
    """One configuration: its own solver instance of the build of its compiled options."""

    def __init__(self, problem, mode, settings, build_dir):
        compiled = {k: settings[k] for k in ("qp_solver", "hpipm_mode")}
        self.solver = PA.Solver(problem, mode, build_dir, tag="sweep_", settings=compiled)
        self.solver.settings = dict(settings)
        ocp = self.solver.ocp
        if settings["qp_solver_cond_N"] is not None:
            ocp.update_qp_solver_cond_N(settings["qp_solver_cond_N"])
        ocp.options_set("qp_warm_start", settings["qp_solver_warm_start"])
        ocp.options_set("warm_start_first_qp", int(settings["nlp_solver_warm_start_first_qp"]))
        self.mode = mode
        self.passes = []
        self.restart()

    def restart(self):
        """A new pass: a cold start, as the bench's replays start."""
        self.solver.reset()
        self.answers = {"times_us": [], "iterations": [], "converged": [], "u": [], "qp_iter": [],
                        "thread_cpu_us": []}
        self.passes.append(self.answers)

    def run(self, start, count):
        for i in range(start, start + count):
            r = self.solver.solve(i)
            for k in ("iterations", "converged", "u", "thread_cpu_us"):
                self.answers[k].append(r[k])
            self.answers["times_us"].append(r["time_us"])
            qp = np.asarray(self.solver.ocp.get_stats("qp_iter")).ravel()
            self.answers["qp_iter"].append(int(qp[1:].sum()) if qp.size > 1 else int(qp.sum()))


def score_passes(problem, passes, warmup, cost_fn):
    """`harness.score` of each pass; timings: the median over the passes of each pass's
    figure (with every pass's median), accuracy: the worst pass's."""
    per = []
    for a in passes:
        row = harness.score(problem, a, warmup, cost_fn)
        row["qp_iterations"] = float(np.median(a["qp_iter"][warmup:]))
        row["thread_cpu_median"] = float(np.median(a["thread_cpu_us"][warmup:]))
        per.append(row)
    out = dict(per[0])
    for k in ("median", "p90", "p99", "mean", "thread_cpu_median", "iterations", "qp_iterations"):
        out[k] = float(np.median([r[k] for r in per]))
    for k in ("max", "u0_err", "cost_rel_err", "not_converged", "iterations_max"):
        out[k] = max(r[k] for r in per)
    out["median_passes"] = [r["median"] for r in per]
    out["thread_cpu_median_passes"] = [r["thread_cpu_median"] for r in per]
    return out


def accurate(row, default):
    """No failed solve, and u0_err / cost_rel_err within ACCURACY_FACTOR of the default's
    (or, where the default's is far below the SQP tolerance, within 1e-7 of u0_err and
    1e-9 of cost_rel_err above it: differences at the solver tolerance's level)."""
    if row["not_converged"]:
        return False
    u_ok = row["u0_err"] <= max(ACCURACY_FACTOR * default["u0_err"], default["u0_err"] + 1e-7)
    c_ok = row["cost_rel_err"] <= max(ACCURACY_FACTOR * default["cost_rel_err"],
                                      default["cost_rel_err"] + 1e-9)
    return u_ok and c_ok


def main(args):
    os.makedirs(args.out, exist_ok=True)
    count = args.warmup + args.counted
    paths = harness.make_problems(args.bin, args.out, args.horizons, count)
    result = {"count": count, "warmup": args.warmup, "block": args.block, "passes": args.passes,
              "only": args.only, "machine": harness.machine(),
              "accuracy_factor": ACCURACY_FACTOR, "horizons": {}}
    for n in args.horizons:
        with open(paths[n]) as f:
            problem = json.load(f)
        t0 = time.perf_counter()
        insts = [Instance(problem, mode, s, os.path.join(args.out, "builds"))
                 for mode in args.modes for s in configs(n, args.only)]
        print(f"N={n}: {len(insts)} configurations built/loaded in {time.perf_counter() - t0:.0f} s",
              file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        for p in range(args.passes):
            if p:
                for inst in insts:
                    inst.restart()
            for b, start in enumerate(range(0, count, args.block)):
                r = (b + p) % len(insts)
                for inst in insts[r:] + insts[:r]:
                    inst.run(start, min(args.block, count - start))
        print(f"N={n}: replays {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
        cost_fn = O.cost_function(problem, n)
        rows = {}
        for inst in insts:
            row = score_passes(problem, inst.passes, args.warmup, cost_fn)
            row["settings"] = inst.solver.settings
            rows.setdefault(inst.mode, {})[label(inst.solver.settings)] = row
        for mode, table in rows.items():
            default = table["default"]
            for row in table.values():
                row["accurate"] = accurate(row, default)
                row["median_vs_default"] = row["median"] / default["median"]
            ok = {k: v for k, v in table.items() if v["accurate"]}
            best = min(ok, key=lambda k: ok[k]["median"])
            result["horizons"].setdefault(str(n), {})[mode] = {"rows": table, "fastest_accurate": best}
        with open(os.path.join(args.out, "sweep.json"), "w") as f:
            json.dump(result, f, indent=1)
    print_table(result)


def print_table(result):
    for n, modes in result["horizons"].items():
        for mode, d in modes.items():
            print(f"\nN = {n}, {mode}: time_tot median / p99 us, thread CPU median us, SQP iterations"
                  " (median, max), QP iterations (median per solve), u0_err max, cost_rel_err max,"
                  " failed, accurate", file=OUT)
            for k, r in sorted(d["rows"].items(), key=lambda kv: kv[1]["median"]):
                mark = " <- fastest accurate" if k == d["fastest_accurate"] else ""
                print(f"  {k:30} {r['median']:>8.0f} / {r['p99']:>7.0f} {r['thread_cpu_median']:>8.0f}"
                      f"  it {r['iterations']:.0f} ({r['iterations_max']})  qp {r['qp_iterations']:>5.1f}"
                      f"  u0 {r['u0_err']:.1e}  c {r['cost_rel_err']:.1e}  {r['not_converged']:>3}"
                      f"  {'yes' if r['accurate'] else 'no '}  {r['median_vs_default']:.2f}x{mark}"
                      + (f"  passes {'/'.join(f'{m:.0f}' for m in r['median_passes'])}"
                         if len(r.get("median_passes", [])) > 1 else ""), file=OUT)
    OUT.flush()


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--out", default="target/bench/acados_sweep")
    ap.add_argument("--horizons", type=int, nargs="+", default=[5, 100])
    ap.add_argument("--modes", nargs="+", default=["sqp", "rti"])
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--counted", type=int, default=200)
    ap.add_argument("--block", type=int, default=20)
    ap.add_argument("--passes", type=int, default=1, help="whole replays per configuration")
    ap.add_argument("--only", nargs="+", default=None,
                    help="labels of the settings to try (as the table prints them; the default always)")
    main(ap.parse_args())
