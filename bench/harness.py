"""`make bench` (issue #6): ours against CasADi and acados on the identical OCP, in
one run on one machine, interleaved.

1. `etqmpc-bench problem` writes, per horizon N, the replay: the Case I reference
   from t0 = 2 s, the initial states of a closed loop of our SQP at kkt 1e-10 on
   the nominal model from a small offset, and that tight solution (the accuracy
   reference). Every tool solves exactly these problems in this order, each
   warm-started from its own previous solution shifted by one tick.
2. Three solver processes speak the JSON-lines protocol of `worker.py`: ours (Rust),
   CasADi (Python 3.11) and acados (Python 3.12; each mode in two configurations, its
   defaults and "tuned", `peer_acados.TUNED`, chosen by bench/acados_settings_sweep.py).
   For each N the solves go in blocks; in every block each tool/mode runs the same
   solves, in a rotated order.
3. Each tool's timer: ours a Rust Instant around `Nmpc::solve`, CasADi
   `t_wall_total`, acados `time_tot`. The first WARMUP solves are not counted.
4. Accuracy per solve against the reference: `max |u0 - u0_ref| / Umax` and the
   relative difference of the cost, every plan scored by one evaluator
   (`ocp.cost_function`: the plan rolled out on the nominal model).
5. Growth with the horizon, ours alone: the shortest and longest horizon's
   whole replays back to back, the ratio of their medians per pass (paired, so
   the machine's load cancels; `paired_growth`).
6. Closed loop, Case I: three rounds, each running ours (the default and, right
   before or after it, the other `nmpc.qp_active_set`), the portable build and
   acados RTI (default and tuned; exact feedback, and replayed on our quantized
   states) once, in a rotated order; every figure is the median over the rounds, and
   the two `qp_active_set` values are also compared per round (paired). Every tool's
   closed-loop figure is the calling thread's CPU time (CLOCK_THREAD_CPUTIME_ID): ours
   around each controller tick, acados' around each tick's C solve call; acados' own
   `time_tot` (a wall clock, which also counts the time other processes held the core)
   is kept as a second figure (`closed_loop_acados_time_tot_s_per_sim_s`).

Ours is built for the instruction set acados' BLASFEO in the wheel is built for
(HASWELL: AVX2, FMA) where this CPU has it (`bench.mk`, BENCH_RUSTFLAGS); the
closed loop is run a second time with the default (portable x86-64) build given as
`--bin-portable`, which is what `make build` and the FMU use.

Usage: python bench/harness.py --bin target/bench-build/release/etqmpc-bench --out target/bench
       [--bin-portable target/release/etqmpc-bench] [--rustflags FLAGS]
       [--quick] [--qp-solver riccati|clarabel] [--inner target/bench/inner.json]
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import ocp as O  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
TOOLS = [  # (summary key, process, mode)
    ("ours_sqp", "ours", "sqp"),
    ("ours_rti", "ours", "rti"),
    ("acados_sqp", "acados", "sqp"),
    ("acados_rti", "acados", "rti"),
    ("acados_sqp_tuned", "acados", "sqp_tuned"),
    ("acados_rti_tuned", "acados", "rti_tuned"),
    ("casadi_sqp", "casadi", "sqp"),
    ("casadi_ipopt", "casadi", "ipopt"),
]


class Proc:
    """A solver process speaking the worker protocol."""

    def __init__(self, name, argv, env=None):
        self.name = name
        self.p = subprocess.Popen(
            argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env, bufsize=1
        )
        self.ready = self._read()

    def _read(self):
        line = self.p.stdout.readline()
        if not line:
            raise RuntimeError(f"{self.name}: process ended (rc {self.p.poll()})")
        d = json.loads(line)
        if "error" in d:
            raise RuntimeError(f"{self.name}: {d['error']}\n{d.get('trace', '')}")
        return d

    def ask(self, req):
        self.p.stdin.write(json.dumps(req) + "\n")
        self.p.stdin.flush()
        return self._read()

    def close(self):
        self.p.stdin.close()
        self.p.wait(timeout=60)


def make_problems(binary, out, horizons, count):
    paths = {}
    for n in horizons:
        path = os.path.join(out, f"problem_{n}_{count}.json")
        fresh = os.path.exists(path) and os.path.getmtime(path) > os.path.getmtime(binary)
        if fresh:
            with open(path) as f:
                fresh = json.load(f)["count"] == count
        if not fresh:
            t = time.perf_counter()
            subprocess.run(
                [binary, "problem", "--n", str(n), "--count", str(count), "--out", path], check=True
            )
            print(f"  problem N={n}: {time.perf_counter() - t:.1f} s", flush=True)
        paths[n] = path
    return paths


def paired_growth(proc, short, long, count, warmup, passes):
    """Ours alone, the growth of the median from the shortest to the longest
    horizon with both timed under the same load: each pass replays both whole,
    one right after the other (which one first alternates), and the ratio of
    the two medians is taken per pass. In the table above the horizons run one
    after another, minutes apart, in blocks between the peers' blocks, so a
    change of the machine's load between them moves that ratio (measured: 27.5x
    to 44.0x on one day for the same binary), and so do the peers evicting our
    buffers from the caches between blocks (N = 5's median was 23-29 us there
    and 19.4 us alone). Blocks of the two horizons alternating in one process were
    tried: N = 5's median then lands at 19.4 or 24 us from pass to pass (the
    N = 100 solver's buffers evicting its own), the whole replays do not."""
    print(f"== growth N = {long} / N = {short}, ours alone, paired ({passes} passes)", flush=True)
    out = {}
    for mode in ("sqp", "rti"):
        ratios, medians = [], {short: [], long: []}
        for p in range(passes):
            m = {}
            for n in ((short, long) if p % 2 == 0 else (long, short)):
                a = proc.ask({"n": n, "mode": mode, "start": 0, "count": count})
                m[n] = float(np.median(a["times_us"][warmup:]))
                medians[n].append(m[n])
            ratios.append(m[long] / m[short])
        out[mode] = {"ratio_median": float(np.median(ratios)), "ratio_passes": ratios,
                     "median_us": {str(n): float(np.median(v)) for n, v in medians.items()}}
    return {"short": short, "long": long, "passes": passes, **out}


def pct(v, q):
    return float(np.percentile(v, q, method="nearest"))


def score(problem, answers, warmup, cost_fn):
    """Per-tool statistics over the counted solves."""
    n = problem["n"]
    t = np.array(answers["times_us"][warmup:])
    idx = range(warmup, len(answers["times_us"]))
    umax = problem["u_max"]
    u0_err, cost_err = [], []
    for i in idx:
        s = problem["solves"][i]
        u = np.asarray(answers["u"][i], dtype=float)
        u0_err.append(float(np.max(np.abs(u[: O.NU] - np.asarray(s["u"][: O.NU]))) / umax))
        j = float(cost_fn(np.array(s["x0"]), O.refs_window(problem, i), O.plan_matrix(u, n))[0])
        cost_err.append(abs(j - s["cost"]) / max(abs(s["cost"]), 1e-12))
    it = np.array(answers["iterations"][warmup:])
    conv = np.array(answers["converged"][warmup:], dtype=bool)
    return {
        "median": float(np.median(t)),
        "p90": pct(t, 90),
        "p99": pct(t, 99),
        "max": float(t.max()),
        "mean": float(t.mean()),
        "iterations": float(np.median(it)),
        "iterations_mean": float(it.mean()),
        "iterations_max": int(it.max()),
        "u0_err": float(np.max(u0_err)),
        "u0_err_median": float(np.median(u0_err)),
        "cost_rel_err": float(np.max(cost_err)),
        "cost_rel_err_median": float(np.median(cost_err)),
        "not_converged": int((~conv).sum()),
        "solves": int(len(t)),
    }


def run(args):
    out = args.out
    os.makedirs(out, exist_ok=True)
    horizons = [5, 20] if args.quick else [5, 10, 20, 50, 100]
    warmup, counted, block = (10, 40, 10) if args.quick else (20, 200, 20)
    count = warmup + counted
    t_start = time.perf_counter()
    print(f"== problems (N = {horizons}, {count} solves each)", flush=True)
    paths = make_problems(args.bin, out, horizons, count)
    problems = {}
    for n, p in paths.items():
        with open(p) as f:
            problems[n] = json.load(f)
    plist = [paths[n] for n in horizons]

    print("== starting solver processes (acados generates and compiles its solvers)", flush=True)
    ours_argv = [args.bin, "serve", *plist]
    if args.qp_solver:
        ours_argv += ["--qp-solver", args.qp_solver]
    acados_root = os.path.join(HERE, ".acados-root")
    env = dict(os.environ, ACADOS_SOURCE_DIR=acados_root,
               LD_LIBRARY_PATH=os.path.join(acados_root, "lib"))
    procs = {
        "ours": Proc("ours", ours_argv),
        "casadi": Proc("casadi", [os.path.join(HERE, ".venv-casadi/bin/python"),
                                  os.path.join(HERE, "peer_casadi.py"), *plist]),
        "acados": Proc("acados", [os.path.join(HERE, ".venv-acados/bin/python"),
                                  os.path.join(HERE, "peer_acados.py"),
                                  os.path.join(out, "acados"), *plist], env=env),
    }
    ours_settings = procs["ours"].ready.get("settings", {})
    print(f"  acados build/load {procs['acados'].ready.get('build_s', 0):.1f} s", flush=True)

    results = {k: {} for k, _, _ in TOOLS}
    activity = {}
    crosscheck = {}
    for n in horizons:
        answers = {k: {"times_us": [], "iterations": [], "converged": [], "u": []} for k, _, _ in TOOLS}
        t_n = time.perf_counter()
        for b, start in enumerate(range(0, count, block)):
            order = TOOLS[b % len(TOOLS):] + TOOLS[: b % len(TOOLS)]
            for key, proc, mode in order:
                a = procs[proc].ask({"n": n, "mode": mode, "start": start, "count": block})
                for f in answers[key]:
                    answers[key][f].extend(a[f])
        cost_fn = O.cost_function(problems[n], n)
        for key, _, _ in TOOLS:
            results[key][str(n)] = score(problems[n], answers[key], warmup, cost_fn)
        activity[str(n)] = problems[n]["activity"]
        # Independent check of the reference: IPOPT at 1e-10, cold, every 20th solve.
        cc = procs["casadi"].ask({"op": "crosscheck", "n": n, "every": 20 if not args.quick else 25})
        errs, cerrs = [], []
        for i, u in zip(cc["index"], cc["u"]):
            s = problems[n]["solves"][i]
            errs.append(float(np.max(np.abs(np.array(u[:6]) - s["u"][:6]))) / problems[n]["u_max"])
            j = float(cost_fn(np.array(s["x0"]), O.refs_window(problems[n], i), O.plan_matrix(u, n))[0])
            cerrs.append(abs(j - s["cost"]) / s["cost"])
        crosscheck[str(n)] = {"solves": len(errs), "u0_err_max": max(errs),
                              "cost_rel_err_max": max(cerrs), "ipopt_converged": all(cc["converged"])}
        print(f"  N={n}: {time.perf_counter() - t_n:.1f} s", flush=True)

    growth = paired_growth(procs["ours"], horizons[0], horizons[-1], count, warmup,
                           passes=3 if args.quick else 7)

    print("== closed loop, Case I", flush=True)
    # Every closed-loop figure is the median of `reps` runs, and the runs are
    # interleaved: each round runs ours (default and portable builds, with
    # the other value of `nmpc.qp_active_set`, the active-set Newton for the QPs
    # after the first of a solve, and with `nmpc.rti`, one SQP iteration per
    # solve: the real-time iteration at each event) and acados (default and tuned RTI; exact feedback
    # and the quantized replay) once, in a rotated order, so that a change of the
    # machine's load during the bench moves every figure of a round alike.
    reps = 1 if args.quick else 3

    def closed_loop(binary, extra=()):
        argv = [binary, "closed-loop", "--reps", "1", *extra]
        if args.qp_solver:
            argv += ["--qp-solver", args.qp_solver]
        return json.loads(subprocess.run(argv, check=True, capture_output=True, text=True).stdout)

    # The first run fixes the scenario (settings, reference, the quantized states
    # ETQMPC saw: all deterministic) and is the default's run of round 0.
    first = closed_loop(args.bin)
    other_as = not first["nmpc_settings"].get("qp_active_set", False)
    flag = ["--qp-active-set", str(other_as).lower()]
    ocp_cl = dict(first["ocp"], n=first["horizon"], duration=first["duration"])
    acados_requests = {}
    variants = (("", "rti"), ("_tuned", "rti_tuned"))  # acados with its defaults, and tuned
    for variant, mode in variants:
        acados_requests[f"exact{variant}"] = {"op": "closed_loop", "mode": mode, "ocp": ocp_cl,
                                              "refs": first["refs"], "x0": first["uuv0"]}
        # The same feedback as ETQMPC's: acados RTI on the quantized states of our run.
        acados_requests[f"quantized{variant}"] = {"op": "replay_states", "mode": mode, "ocp": ocp_cl,
                                                  "refs": first["refs"], "states": first["quantized_states"]}
    runs_of = {"ours": [first["runs"]], "other": [], "rti": [], "portable": [],
               **{f"acados_{k}": [] for k in acados_requests}}

    def ours_pair(r):
        # The default, the other `qp_active_set` and RTI back to back (alternating
        # the order), so that their per-round ratios are paired.
        pair = [("ours", []), ("rti", ["--rti", "true"])]
        if not args.quick:
            pair.insert(1, ("other", flag))
        for key, extra in (pair if r % 2 == 0 else pair[::-1]):
            if not (r == 0 and key == "ours"):
                runs_of[key].append(closed_loop(args.bin, extra)["runs"])

    def acados_job(k):
        return lambda r: runs_of[f"acados_{k}"].append(procs["acados"].ask(acados_requests[k]))

    jobs = [ours_pair, *(acados_job(k) for k in acados_requests)]
    if args.bin_portable:
        jobs.append(lambda r: runs_of["portable"].append(closed_loop(args.bin_portable)["runs"]))
    for r in range(reps):
        # Round 0 starts with ours (its first run is `first`); later rounds rotate.
        for job in jobs[r % len(jobs):] + jobs[: r % len(jobs)]:
            job(r)
    duration = first["duration"]
    runs = merge_closed_loop_runs(runs_of["ours"], duration)
    rti = merge_closed_loop_runs(runs_of["rti"], duration)
    portable = merge_closed_loop_runs(runs_of["portable"], duration) if args.bin_portable else None
    # acados' rows: the run with the median thread CPU time (the like-for-like clock),
    # and the median of the runs' `time_tot` sums beside it.
    acados_rows = {}
    rows = [(f"acados_rti{v}_{feedback}", f"{req}{v}") for v, _ in variants
            for feedback, req in (("every_step", "exact"), ("on_quantized_states", "quantized"))]
    for key, req in rows:
        runs_k = runs_of[f"acados_{req}"]
        row = median_run(runs_k, "solver_cpu_s_per_sim_s")
        row["time_tot_s_per_sim_s_runs"] = [r["time_tot_s_per_sim_s"] for r in runs_k]
        row["time_tot_s_per_sim_s"] = float(np.median(row["time_tot_s_per_sim_s_runs"]))
        acados_rows[key] = row
    # The p99 target at N = 100 with the constraints the closed loop activates
    # (the replay above activates none): Case I run at N = 100, wall time per
    # solve; one run each, the two settings back to back.
    long_horizon = None if args.quick else closed_loop(args.bin, ["--horizon", "100"])["runs"]
    # `nmpc.qp_first_active_set_min_horizon` (default 8): the Newton tried on the
    # first QP of each solve too, from N = 8 up. Each horizon with the choice its
    # default does not make: on at Case I's N = 5, off at N = 100; one run each.
    first_active_set = None if args.quick else {
        "runs_on": closed_loop(args.bin, ["--qp-first-active-set", "true"])["runs"],
        "runs_n100_off": closed_loop(args.bin, ["--qp-first-active-set", "false",
                                                "--horizon", "100"])["runs"],
    }
    other_active_set = None if args.quick else {
        "qp_active_set": other_as,
        "runs": merge_closed_loop_runs(runs_of["other"], duration),
        "runs_n100": closed_loop(args.bin, flag + ["--horizon", "100"])["runs"],
        # Per round, CPU with the other value over the default's in the same round:
        # paired, so that the load of a round cancels.
        "cpu_ratio_per_round": {
            label: [o[label]["controller_cpu_s_per_sim_s"] / d[label]["controller_cpu_s_per_sim_s"]
                    for d, o in zip(runs_of["ours"], runs_of["other"])]
            for label in first["runs"]},
    }
    for p in procs.values():
        p.close()
    # Each figure: the median over the rounds, and its value in every round
    # (the spread the table prints).
    rows = {k: runs[k] for k in ("etqmpc", "mpc", "etqmpc_exact", "mpc_exact")}
    rows.update({f"{k}_rti{e}": rti[f"{k}{e}"] for k in ("etqmpc", "mpc") for e in ("", "_exact")})
    if portable:
        rows.update({f"{k}_portable": portable[k] for k in ("etqmpc", "mpc")})
    closed = {k: r["controller_cpu_s_per_sim_s"] for k, r in rows.items()}
    closed_runs = {k: r["controller_cpu_s_per_sim_s_runs"] for k, r in rows.items()}
    for k, r in acados_rows.items():
        closed[k] = r["solver_cpu_s_per_sim_s"]
        closed_runs[k] = r["solver_cpu_s_per_sim_s_runs"]
    inner = None
    if args.inner and os.path.exists(args.inner):
        with open(args.inner) as f:
            inner = json.load(f)
    summary = {
        "solve_time_us": results,
        "closed_loop_cpu_s_per_sim_s": closed,
        "closed_loop_cpu_s_per_sim_s_runs": closed_runs,
        "closed_loop_clock": "thread CPU time (CLOCK_THREAD_CPUTIME_ID): ours around each controller "
                             "tick, acados around each tick's acados_solve call",
        # acados' own time_tot (wall clock inside acados_solve), summed per simulated second.
        "closed_loop_acados_time_tot_s_per_sim_s": {k: r["time_tot_s_per_sim_s"]
                                                    for k, r in acados_rows.items()},
        "closed_loop_acados_time_tot_s_per_sim_s_runs": {k: r["time_tot_s_per_sim_s_runs"]
                                                         for k, r in acados_rows.items()},
        "closed_loop_horizon": first["horizon"],
        "closed_loop_n100": long_horizon,
        "closed_loop_other_qp_active_set": other_active_set,
        "closed_loop_other_first_qp_active_set": first_active_set,
        # `nmpc.rti`, per round over the default's in the same round (paired).
        "closed_loop_rti_cpu_ratio_per_round": {
            label: [o[label]["controller_cpu_s_per_sim_s"] / d[label]["controller_cpu_s_per_sim_s"]
                    for d, o in zip(runs_of["ours"], runs_of["rti"])]
            for label in first["runs"]},
        "closed_loop_detail": {"ours": runs, "ours_portable": portable, "ours_rti": rti, **acados_rows},
        "acados_tuned_settings": procs["acados"].ready.get("tuned_settings"),
        "ours_rustflags": args.rustflags,
        "inner_us": inner,
        "growth_paired": growth,
        "activity": activity,
        "reference_crosscheck_ipopt_1e-10": crosscheck,
        "ours_settings": ours_settings,
        "qp_solver": ours_settings.get("qp_solver", "clarabel (no qp_solver setting in this build)"),
        "machine": machine(),
        "quick": bool(args.quick),
        "warmup": warmup,
        "counted_solves": counted,
        "bench_wall_s": time.perf_counter() - t_start,
        "casadi_version": procs["casadi"].ready.get("version"),
    }
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
    print_table(summary, horizons)
    print(f"\nwrote {os.path.join(out, 'summary.json')} ({summary['bench_wall_s']:.0f} s)")


# The figures of a closed-loop row that are timings: the median of the runs is
# taken per figure (as `etqmpc-bench closed-loop --reps` does); the rest of the
# row (solves, MSE, per-solve wall times) is the median-CPU run's.
TIMED_KEYS = ("controller_cpu_s_per_sim_s", "controller_wall_s_per_sim_s", "solve_wall_s_per_sim_s",
              "non_solve_wall_s_per_sim_s", "setup_cpu_s", "whole_run_wall_s")


def median_run(runs, key):
    """The run with the median `key` (a copy), with `reps` and every run's `key` as `<key>_runs`."""
    runs = sorted(runs, key=lambda r: r[key])
    pick = dict(runs[len(runs) // 2])
    pick["reps"] = len(runs)
    pick[f"{key}_runs"] = [r[key] for r in runs]
    return pick


def merge_closed_loop_runs(runs, duration):
    """One row per controller from single-rep `closed-loop` outputs (`runs` of each)."""
    merged = {}
    for label in runs[0]:
        rows = [r[label] for r in runs]
        row = median_run(rows, "controller_cpu_s_per_sim_s")
        for key in TIMED_KEYS:
            row[key] = float(np.median([r[key] for r in rows]))
        row["realtime_factor"] = duration / row["whole_run_wall_s"]
        merged[label] = row
    return merged


def machine():
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "loadavg_at_end": os.getloadavg()}


def print_table(s, horizons):
    r = s["solve_time_us"]
    print("\nPer solve (us; median / p99; iterations median; u0_err = max |u0-u0_ref|/Umax;"
          " cost = max rel. cost error)")
    hdr = f"{'tool':17}" + "".join(f"{'N=' + str(n):>34}" for n in horizons)
    print(hdr)
    for key, _, _ in TOOLS:
        row = f"{key:17}"
        for n in horizons:
            d = r[key][str(n)]
            row += f"{d['median']:>9.0f}/{d['p99']:>7.0f} it{d['iterations']:>4.1f} " \
                   f"u{d['u0_err']:>7.1e} c{d['cost_rel_err']:.0e}"
        print(row)
    print("\nRatios of medians (ours / peer)")
    for ours, peers in (("ours_sqp", ["acados_sqp", "acados_sqp_tuned", "casadi_sqp", "casadi_ipopt"]),
                        ("ours_rti", ["acados_rti", "acados_rti_tuned"])):
        for p in peers:
            print(f"{ours + ' / ' + p:28}" + "".join(
                f"{r[ours][str(n)]['median'] / r[p][str(n)]['median']:>9.2f}" for n in horizons))
    for key in ("ours_sqp", "ours_rti", "acados_sqp", "acados_rti", "acados_sqp_tuned", "acados_rti_tuned"):
        a, b = r[key][str(horizons[0])]["median"], r[key][str(horizons[-1])]["median"]
        print(f"{key}: N={horizons[-1]} / N={horizons[0]} median = {b / a:.1f}x (the table's, unpaired)")
    g = s.get("growth_paired")
    if g:
        for mode in ("sqp", "rti"):
            d = g[mode]
            print(f"ours_{mode}, alone and paired ({g['passes']} passes): "
                  f"N={g['long']} / N={g['short']} median = {d['ratio_median']:.1f}x "
                  f"({min(d['ratio_passes']):.1f}-{max(d['ratio_passes']):.1f}; "
                  f"{d['median_us'][str(g['long'])]:.0f} / {d['median_us'][str(g['short'])]:.1f} us)")
    c = s["closed_loop_cpu_s_per_sim_s"]
    tt = s.get("closed_loop_acados_time_tot_s_per_sim_s", {})
    print("\nClosed loop, Case I: controller CPU s per simulated s, thread CPU time for every tool"
          " (median of interleaved runs; their range; acados: also its own time_tot, wall)")
    for k, v in c.items():
        spread = s.get("closed_loop_cpu_s_per_sim_s_runs", {}).get(k)
        rng = f"  ({min(spread):.4f}-{max(spread):.4f})" if spread and len(spread) > 1 else ""
        extra = f"   time_tot {tt[k]:.4f}" if k in tt else ""
        print(f"  {k:36} {v:.4f}{rng}{extra}")
    d = s["closed_loop_detail"]
    for variant in ("", "_tuned"):
        ex, q = d[f"acados_rti{variant}_every_step"], d[f"acados_rti{variant}_on_quantized_states"]
        print(f"  etqmpc / acados_rti{variant}_every_step = {c['etqmpc'] / c[f'acados_rti{variant}_every_step']:.2f}"
              f" (time_tot: {c['etqmpc'] / tt[f'acados_rti{variant}_every_step']:.2f}; ours built with"
              f" RUSTFLAGS '{s.get('ours_rustflags') or ''}')")
        print(f"  etqmpc / acados_rti{variant}_on_quantized_states = "
              f"{c['etqmpc'] / c[f'acados_rti{variant}_on_quantized_states']:.2f}"
              f" (time_tot: {c['etqmpc'] / tt[f'acados_rti{variant}_on_quantized_states']:.2f}; acados per tick:"
              f" thread CPU median {q['solve_thread_cpu_us_median']:.0f} us, time_tot median"
              f" {q['solve_time_us_median']:.0f} us, {q['qp_iterations_mean']:.1f} QP iterations;"
              f" exact feedback: {ex['solve_thread_cpu_us_median']:.0f} / {ex['solve_time_us_median']:.0f} us)")
        # Like for like without the quantizer: the event trigger alone against every tick.
        print(f"  etqmpc_exact / acados_rti{variant}_every_step = "
              f"{c['etqmpc_exact'] / c[f'acados_rti{variant}_every_step']:.2f} (both on exact feedback)")
    if "etqmpc_rti" in c:
        e, paired = d["ours_rti"]["etqmpc"], s.get("closed_loop_rti_cpu_ratio_per_round", {}).get("etqmpc", [])
        print(f"  with nmpc.rti (one SQP iteration per solve): etqmpc_rti / default etqmpc per round "
              + ", ".join(f"{x:.2f}" for x in paired)
              + f"; {e['solves']} solves, MSE {e['mse_position_mean']:.2e}, whole run {e['realtime_factor']:.0f}x")
        for variant in ("", "_tuned"):
            print(f"  etqmpc_rti / acados_rti{variant}_every_step = "
                  f"{c['etqmpc_rti'] / c[f'acados_rti{variant}_every_step']:.2f},"
                  f" / acados_rti{variant}_on_quantized_states = "
                  f"{c['etqmpc_rti'] / c[f'acados_rti{variant}_on_quantized_states']:.2f}")
    if "etqmpc_portable" in c:
        print(f"  etqmpc_portable / acados_rti_every_step = "
              f"{c['etqmpc_portable'] / c['acados_rti_every_step']:.2f} (default build)")
    for key in ("ours", "ours_portable"):
        e = (s["closed_loop_detail"].get(key) or {}).get("etqmpc")
        if e:
            print(f"  ETQMPC whole 20 s run ({key}): {e['whole_run_wall_s']:.3f} s = "
                  f"{e['realtime_factor']:.0f}x real time")
    other = s.get("closed_loop_other_qp_active_set") or {}
    if other:
        print(f"\nWith nmpc.qp_active_set = {str(other['qp_active_set']).lower()} instead:"
              " controller CPU s per simulated s")
        for k, v in other["runs"].items():
            base = s["closed_loop_detail"]["ours"][k]["controller_cpu_s_per_sim_s"]
            paired = (other.get("cpu_ratio_per_round") or {}).get(k) or []
            rounds = ", ".join(f"{x:.2f}" for x in paired)
            print(f"  {k:14} {v['controller_cpu_s_per_sim_s']:.4f} ({v['controller_cpu_s_per_sim_s'] / base:.2f}"
                  f" of the default; per round {rounds}; {v['solves']} solves, MSE {v['mse_position_mean']:.2e})")
        print(f"  etqmpc / acados_rti_every_step = "
              f"{other['runs']['etqmpc']['controller_cpu_s_per_sim_s'] / c['acados_rti_every_step']:.2f},"
              f" / acados_rti_on_quantized_states = "
              f"{other['runs']['etqmpc']['controller_cpu_s_per_sim_s'] / c['acados_rti_on_quantized_states']:.2f};"
              f" whole run {other['runs']['etqmpc']['realtime_factor']:.0f}x real time")
    q_as = f"qp_active_set = {str(other.get('qp_active_set')).lower()}"
    first = s.get("closed_loop_other_first_qp_active_set") or {}
    for title, block in ((f"Case I (N = {s.get('closed_loop_horizon')})",
                          s["closed_loop_detail"]["ours"]),
                         ("Case I at N = 100", s.get("closed_loop_n100")),
                         ("Case I, nmpc.rti", d.get("ours_rti")),
                         (f"Case I, {q_as}", other.get("runs")),
                         (f"Case I at N = 100, {q_as}", other.get("runs_n100")),
                         ("Case I, first QP's Newton on (default off at N < 8)", first.get("runs_on")),
                         ("Case I at N = 100, first QP's Newton off (default on)",
                          first.get("runs_n100_off"))):
        if not block:
            continue
        print(f"\n{title}: wall time per solve, us (median / p99 / max, solves over 2 ms;"
              " controller CPU s per simulated s)")
        for k, v in block.items():
            p = v["solve_us"]
            print(f"  {k:14} {p['median']:>8.0f} / {p['p99']:>7.0f} / {p['max']:>7.0f}"
                  f"  {p['over_2ms']:>4} of {v['solves']}  {v['controller_cpu_s_per_sim_s']:.4f}")
    if s["inner_us"]:
        print("\nInner pieces (median us):", json.dumps(s["inner_us"].get("median_us", s["inner_us"])))


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--qp-solver", default=None)
    ap.add_argument("--inner", default=None)
    ap.add_argument("--bin-portable", default=None)
    ap.add_argument("--rustflags", default="")
    run(ap.parse_args())
