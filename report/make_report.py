#!/usr/bin/env python3
"""Write the demo's static HTML report: the paper's figures for our runs, Tables 1-3 beside
the paper's, the cross-tool section, the benchmark and reliability tables (issue #8).

    .venv/bin/python report/make_report.py [--results results] [--bench target/bench/summary.json]

Reads what `make demo` wrote under --results (case{1,2}/, sweep{1,2}/, study{1,2}/,
mujoco_case2/, reliability/) and writes <results>/report.html with its PNGs in
<results>/report_files/. Anything missing is stated in the report, never fatal, so the same
script serves the short browser check of `make test`.
"""

from __future__ import annotations

import argparse
import html
import json
import math
import shutil
import sys
import time
from pathlib import Path

import numpy as np
from figures import (  # first matplotlib user: it sets the backend and the plot style
    COLORS, NAMES, UNITS, fig_3d, fig_channels, fig_errors, fig_thrust, fig_trigger, fig_sigma, plt,
)

ROOT = Path(__file__).resolve().parent.parent
STATES = ["x", "y", "z", "psi", "u", "v", "w", "r"]
TAU_UNITS = {"tau_X": "N", "tau_Y": "N", "tau_Z": "N", "tau_N": "N m"}
CONTROLLERS = ["etqmpc", "mpc", "bsc"]
FIG_NUMBERS = {  # the paper's figure numbers for Case I / Case II
    "3d": (5, 12), "position": (6, 13), "velocity": (7, 14), "thrust": (8, 15), "tau": (9, 16),
    "trigger": (10, 17), "sigma": (11, 18),
}


def log(msg: str) -> None:
    print(f"[report] {msg}", flush=True)


def load_csv(path: Path) -> dict[str, np.ndarray]:
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {n: np.asarray(data[n], dtype=float) for n in data.dtype.names}


def load_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def fmt(v, digits=3) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if v == 0.0:
            return "0"
        if not math.isfinite(v):
            return str(v)
        a = abs(v)
        if a >= 1e6 or a < 1e-2:
            return f"{v:.{digits - 1}e}"
        if a >= 1e3:
            return f"{v:.0f}"
        return f"{v:.{digits}g}"
    return html.escape(str(v))


def table(header: list[str], rows: list[list], cls: str = "") -> str:
    out = [f'<table class="{cls}"><thead><tr>' + "".join(f"<th>{html.escape(h)}</th>" for h in header)
           + "</tr></thead><tbody>"]
    for r in rows:
        out.append("<tr>" + "".join(f"<td>{c if isinstance(c, str) else fmt(c)}</td>" for c in r) + "</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)


class Report:
    def __init__(self, results: Path, out: Path):
        self.results = results
        self.out = out
        self.files = out.parent / "report_files"
        self.files.mkdir(parents=True, exist_ok=True)
        self.body: list[str] = []
        self.toc: list[tuple[str, str]] = []

    def section(self, anchor: str, title: str) -> None:
        self.toc.append((anchor, title))
        self.body.append(f'<h2 id="{anchor}">{html.escape(title)}</h2>')

    def p(self, text: str) -> None:
        self.body.append(f"<p>{text}</p>")

    def fig(self, fig, name: str, caption: str) -> None:
        path = self.files / f"{name}.png"
        fig.savefig(path, bbox_inches="tight")
        plt.close(fig)
        rel = path.relative_to(self.out.parent).as_posix()
        self.body.append(f'<figure><img src="{rel}" alt="{html.escape(caption)}">'
                         f"<figcaption>{caption}</figcaption></figure>")
        log(f"  figure {rel}")

    def image(self, src: Path, caption: str, name: str) -> None:
        dst = self.files / name
        shutil.copyfile(src, dst)
        rel = dst.relative_to(self.out.parent).as_posix()
        self.body.append(f'<figure class="render"><img src="{rel}" alt="{html.escape(caption)}">'
                         f"<figcaption>{caption}</figcaption></figure>")

    def write(self, title: str, intro: str) -> None:
        toc = "".join(f'<li><a href="#{a}">{html.escape(t)}</a></li>' for a, t in self.toc)
        page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font-family: system-ui, sans-serif; max-width: 1200px; margin: 1em auto; padding: 0 1em;
       color: #222; line-height: 1.45; }}
h1 {{ font-size: 1.7em; }} h2 {{ border-bottom: 2px solid #ccc; margin-top: 2em; }}
figure {{ margin: 1.2em 0; }} figure img {{ max-width: 100%; border: 1px solid #ddd; }}
figure.render {{ display: inline-block; width: 32%; margin: 0.3%; vertical-align: top; }}
figcaption {{ font-size: 0.92em; color: #444; }}
table {{ border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }}
th, td {{ border: 1px solid #bbb; padding: 3px 7px; text-align: right; white-space: nowrap; }}
table.text td, table.text th {{ text-align: left; white-space: normal; }}
th {{ background: #eee; }} td:first-child, th:first-child {{ text-align: left; }}
tr.paper td {{ color: #555; font-style: italic; }}
.missing {{ background: #fff4d6; padding: 0.5em; border-left: 4px solid #e0a800; }}
code {{ background: #f3f3f3; padding: 0 3px; }}
</style></head><body>
<h1>{html.escape(title)}</h1>
{intro}
<nav><ol>{toc}</ol></nav>
{chr(10).join(self.body)}
<p class="generated">Generated by <code>report/make_report.py</code> on {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}.</p>
</body></html>
"""
        self.out.write_text(page)


def mse_table(summary) -> str:
    ctrl, paper = summary["controllers"], summary.get("paper", {})
    rows = []
    for c in CONTROLLERS:
        m = ctrl.get(c)
        if m is None:
            continue
        rows.append([f"<b>{NAMES[c]}</b> (ours)"] + [m["mse"][n] for n in STATES])
        p = (paper.get(c) or {}).get("mse")
        if p:
            rows.append([f"{NAMES[c]} (paper)"] + [p[n] for n in STATES])
            rows.append([f"{NAMES[c]} ours / paper"]
                        + [f"{m['mse'][n] / p[n]:.2g}×" if p[n] else "-" for n in STATES])
    for c in CONTROLLERS:
        m = ctrl.get(f"{c}_exact")
        if m is not None:
            rows.append([f"{NAMES[c]} exact feedback (ours)"] + [m["mse"][n] for n in STATES])
    return table(["controller"] + [f"{n} ({UNITS[n]}²)" for n in STATES], rows, "mse")


def table3(summaries) -> str:
    rows = []
    for case, s in summaries.items():
        ctrl, paper = s["controllers"], s.get("paper", {})
        et, mpc = ctrl.get("etqmpc", {}).get("solves"), ctrl.get("mpc", {}).get("solves")
        pe = (paper.get("etqmpc") or {}).get("solves")
        pm = (paper.get("mpc") or {}).get("solves") or 2000
        ours = (mpc / et - 1) * 100 if et and mpc else None
        theirs = (pm / pe - 1) * 100 if pe else None
        rows.append([f"Case {case}", et, pe, mpc, pm,
                     f"{ours:.0f} %" if ours is not None else "-",
                     f"{theirs:.0f} %" if theirs is not None else "-"])
    return table(["case", "ETQMPC solves (ours)", "ETQMPC solves (paper)", "MPC solves (ours)",
                  "MPC solves (paper)", "computing improvement (ours)", "(paper)"], rows)


def metrics_table(summary) -> str:
    rows = []
    order = [f"{c}{x}" for c in CONTROLLERS for x in ("", "_exact")]
    ctrl = summary["controllers"]
    for label in sorted(ctrl, key=lambda k: order.index(k) if k in order else len(order)):
        m = ctrl[label]
        bsc = label.startswith("bsc")
        ti = {} if bsc else (m.get("trigger_interval_s") or {})
        rows.append([label, "-" if bsc else m.get("solves"), m.get("mse_position_mean"), m.get("mse_velocity_mean"),
                     m.get("final_position_error"), m.get("final_velocity_error"),
                     m.get("max_abs_thrust"), m.get("saturated_fraction"),
                     m.get("thrust_total_variation"), ti.get("mean"), "-" if bsc else m.get("solver_failures"),
                     m.get("bits_per_second")])
    return table(["run", "solves", "pos MSE", "vel MSE", "final pos err (m)", "final vel err (m/s)",
                  "max |U| (N)", "saturated fraction", "thrust TV (N)", "mean trigger interval (s)",
                  "failures", "bits/s"], rows)


# ---------------------------------------------------------------------------------- sections


def case_section(rep: Report, case: int) -> dict | None:
    d = rep.results / f"case{case}"
    summary = load_json(d / "summary.json")
    rep.section(f"case{case}", f"Case {case}: " + ("no disturbance" if case == 1
                                                     else "100 N current per NED axis"))
    if summary is None:
        rep.body.append(f'<p class="missing">not produced in this run: {d}/summary.json is missing '
                        f"(run <code>make demo</code>).</p>")
        return None
    runs = {}
    for c in CONTROLLERS:
        p = d / f"{c}.csv"
        if p.exists():
            log(f"Case {case}: reading {p}")
            runs[c] = load_csv(p)
    if not runs:
        rep.body.append('<p class="missing">no per-run CSV files found.</p>')
        return summary
    n = FIG_NUMBERS
    k = 0 if case == 1 else 1
    log(f"Case {case}: plotting")
    rep.fig(fig_3d(runs, case), f"case{case}_3d",
            f"Case {case} (paper Fig. {n['3d'][k]}): the HOV's dock origin O, the planned reference and "
            "the UUV under ETQMPC, MPC and BSC (quantized absolute feedback).")
    rep.fig(fig_channels(runs, ["x", "y", "z", "psi"], f"Case {case}: position tracking", UNITS),
            f"case{case}_position",
            f"Case {case} (paper Fig. {n['position'][k]}): position and heading against the reference.")
    rep.fig(fig_errors(runs, case), f"case{case}_position_error",
            f"Case {case}: the position tracking error of each controller (not a figure of the paper; "
            "the overlays above hide errors of millimetres).")
    rep.fig(fig_channels(runs, ["u", "v", "w", "r"], f"Case {case}: velocity tracking (body frame)",
                         UNITS), f"case{case}_velocity",
            f"Case {case} (paper Fig. {n['velocity'][k]}): body velocities against the reference. "
            "The NMPC rows chatter on quantized feedback (see the differences below).")
    if "etqmpc" in runs:
        rep.fig(fig_thrust(runs["etqmpc"], case), f"case{case}_thrust",
                f"Case {case} (paper Fig. {n['thrust'][k]}): ETQMPC thruster commands.")
    rep.fig(fig_channels(runs, list(TAU_UNITS), f"Case {case}: body wrench τ = Θ U", TAU_UNITS,
                         ref_prefix=None), f"case{case}_tau",
            f"Case {case} (paper Fig. {n['tau'][k]}): generalized force τ of each controller.")
    if "etqmpc" in runs:
        rep.fig(fig_trigger(runs["etqmpc"], case), f"case{case}_trigger",
                f"Case {case} (paper Fig. {n['trigger'][k]}): ETQMPC solve instants (top; shaded: "
                "dual-mode local law) and the interval between consecutive solves (bottom).")
    sweep = load_json(rep.results / f"sweep{case}" / "sweep.json")
    if sweep and sweep.get("rows"):
        rep.fig(fig_sigma(sweep, case, summary["controllers"].get("mpc", {}).get("solves")), f"case{case}_sigma",
                f"Case {case} (paper Fig. {n['sigma'][k]}): trigger level σ against NMPC solves and MSE "
                f"({len(sweep['rows'])} levels, <code>etqmpc sweep</code>).")
    else:
        rep.body.append(f'<p class="missing">σ sweep not produced in this run: run '
                        f"<code>etqmpc sweep --case {case}</code> (part of <code>make demo</code>).</p>")
    table_no = 1 if case == 1 else 2
    rep.body.append(f"<h3>Table {table_no} (Case {case}): MSE per channel, ours beside the paper's</h3>")
    rep.body.append(mse_table(summary))
    rep.body.append(f"<h3>All runs of Case {case}</h3>")
    rep.body.append(metrics_table(summary))
    return summary


DIFFERENCES = """
<ul>
<li><b>Velocity MSE is about 100× the paper's</b> for both NMPC rows on quantized feedback: with
R = 1e-4 against P = 2e5-1e7 over a 0.05 s horizon the NMPC answers each ~1 cm step of the
absolute quantizer with bang-bang thrust (about half the ticks have a thruster at its bound), so
the velocity chatters while the position stays within the quantizer's resolution. With exact
feedback the same NMPC tracks to MSE ~1e-8 (the <i>exact feedback</i> rows; SPEC §8).</li>
<li><b>Solves</b>: our ETQMPC solves fewer times than the paper's in Case I and more in Case II.
The trigger norm is W = I (SPEC §6); the NMPC is nominal (it does not know the current), so in
Case II the prediction drifts from the plant and the trigger fires more.</li>
<li><b>BSC on quantized feedback is better than the paper's BSC</b> in Case I (our reference is
smoother and the gains are applied exactly); in Case II its position error shows the steady offset
its gains imply under the current.</li>
<li><b>Our planner</b> is SPEC §4's minimum-snap Bézier (3 segments of degree 7), not the paper's
exact trajectory, so per-channel MSE compares controllers on a similar, not identical, path.</li>
</ul>
"""


def machine(m) -> str:
    if not isinstance(m, dict):
        return str(m)
    load = m.get("loadavg_at_end")
    load = f", load average {load[0]:.1f} at the end" if load else ""
    return f"{m.get('cpu', '?')}, {m.get('cores', '?')} cores{load}"


def bench_section(rep: Report, bench_path: Path) -> None:
    rep.section("bench", "Benchmark against CasADi and acados (make bench)")
    b = load_json(bench_path)
    if not b:
        rep.body.append(f'<p class="missing">not produced in this run: run <code>make bench</code> '
                        f"(writes {html.escape(str(bench_path))}).</p>")
        return
    st = b.get("solve_time_us", {})
    ns = sorted({int(n) for tool in st.values() for n in tool}, key=int)
    rows = []
    for tool, per_n in st.items():
        row = [tool]
        for n in ns:
            e = per_n.get(str(n))
            row.append("-" if e is None else f"{e['median'] / 1e3:.3g} / {e['p99'] / 1e3:.3g}")
        rows.append(row)
    rep.p(f"Per-solve time in ms, median / p99, over the same replay of initial states for every tool "
          f"(QP solver of ours: {html.escape(str(b.get('qp_solver', '?')))}; machine: "
          f"{html.escape(machine(b.get('machine')))}; ours built with RUSTFLAGS "
          f"'{html.escape(str(b.get('ours_rustflags') or ''))}', the portable default build "
          f"in the closed loop's *_portable rows; whole bench {fmt(b.get('bench_wall_s'))} s"
          f"{'; quick mode' if b.get('quick') else ''}).")
    rep.body.append(table(["tool"] + [f"N = {n}" for n in ns], rows))
    rows = []
    for tool, per_n in st.items():
        rows.append([tool] + ["-" if per_n.get(str(n)) is None else
                              f"{per_n[str(n)].get('iterations', '-')}; {fmt(per_n[str(n)].get('u0_err'))}; "
                              f"{fmt(per_n[str(n)].get('cost_rel_err'))}" for n in ns])
    rep.p("Accuracy: median iterations; max u0 error / Umax; max relative cost error against the "
          "tight reference solution.")
    rep.body.append(table(["tool"] + [f"N = {n}" for n in ns], rows))
    g = b.get("growth_paired")
    if g:
        lo, hi = str(g["short"]), str(g["long"])
        rep.p(f"Growth from N = {lo} to N = {hi}, ours alone, the two replays back to back in each "
              f"of {g['passes']} passes (paired, so the machine's load cancels): " + "; ".join(
                  f"{mode.upper()} {g[mode]['ratio_median']:.1f}x (passes "
                  f"{min(g[mode]['ratio_passes']):.1f}-{max(g[mode]['ratio_passes']):.1f}; medians "
                  f"{g[mode]['median_us'][hi]:.0f} and {g[mode]['median_us'][lo]:.1f} us)"
                  for mode in ("sqp", "rti")) + ".")
    cl = b.get("closed_loop_cpu_s_per_sim_s")
    if cl:
        rep.p("Closed loop, Case I, controller CPU seconds per simulated second:")
        rep.body.append(table(["controller", "CPU s / sim s"], [[k, v] for k, v in cl.items()]))
    # Wall time of each solve in closed loop: what has to fit the 10 ms period.
    for title, runs in ((f"Case I (N = {b.get('closed_loop_horizon', '?')})",
                         (b.get("closed_loop_detail") or {}).get("ours")),
                        ("Case I at N = 100", b.get("closed_loop_n100")),
                        ("Case I at N = 100 with the first QP's Newton off "
                         "(nmpc.qp_first_active_set_min_horizon = 201; default 8)",
                         (b.get("closed_loop_other_first_qp_active_set") or {}).get("runs_n100_off"))):
        rows = [[k, v["solve_us"]["median"] / 1e3, v["solve_us"]["p99"] / 1e3,
                 v["solve_us"]["max"] / 1e3, f"{v['solve_us']['over_2ms']} of {v['solves']}"]
                for k, v in (runs or {}).items() if "solve_us" in v]
        if rows:
            rep.p(f"{title}: wall time of each solve in closed loop, ms:")
            rep.body.append(table(["run", "median", "p99", "max", "over 2 ms"], rows))


def reliability_section(rep: Report, path: Path) -> None:
    rep.section("reliability", "Reliability: lossy acoustic link, Monte Carlo")
    r = load_json(path)
    if not r:
        rep.body.append(f'<p class="missing">not produced in this run: run <code>etqmpc reliability '
                        f"--out {html.escape(str(path.parent))}</code> (writes "
                        f"{html.escape(str(path))}).</p>")
        return
    rep.p(f"Case {r.get('case')}, {r.get('seeds')} seed(s) per random setting; docked = "
          f"{html.escape(str(r.get('success', '')))}. Wall time {fmt(r.get('wall_seconds'))} s.")
    rows = [[html.escape(str(c.get("case"))), c.get("controller"), c.get("runs"),
             f"{100 * c.get('success_rate', 0):.0f} %", 1e3 * c.get("position_error_median", float("nan")),
             1e3 * c.get("position_error_p95", float("nan")), 1e2 * c.get("velocity_error_median", float("nan")),
             c.get("bits_per_second_mean"), c.get("solves_mean")] for c in r.get("cells", [])]
    rep.body.append(table(["link", "controller", "runs", "docked", "pos err median (mm)",
                           "pos err p95 (mm)", "vel err median (cm/s)", "bits/s", "solves"], rows))


def importers_table(rep: Report, path: Path) -> None:
    """This run's Case I in every FMU importer (fmu/examples/crosstool.py, `make demo` step 6):
    the runs, and which of them are the same run bit for bit."""
    x = load_json(path)
    if not x:
        rep.body.append(f'<p class="missing">FMU importer runs not produced in this run '
                        f"({html.escape(str(path))} missing: <code>fmu/examples/crosstool.py</code>).</p>")
        return
    rep.p(f"This run: Case I ({fmt(x.get('duration_s'))} s) of <code>etqmpc.fmu</code> + "
          "<code>uuv_plant.fmu</code> in each importer, wired by hand and from the SSP package "
          "<code>docking.ssp</code> (<code>fmu/examples/crosstool.py</code>):")
    rows = [[html.escape(name), html.escape(r["tool"]), html.escape(r["order"]), r["solves"],
             100 * r["final_docking_error_m"], r["wall_s"]] for name, r in x.get("runs", {}).items()]
    rep.body.append(table(["run", "importer", "order and clock", "solves", "final docking error (cm)",
                           "wall (s)"], rows))
    rows = []
    for t in x.get("ties", {}).values():
        verdict = ("bit for bit" if t["bit_identical"] else
                   f"<b>different</b>: max |dx| {t['max_state_diff']:.3g}, max |du| {t['max_thrust_diff_N']:.3g} N")
        rows.append([html.escape(t["run"]), html.escape(t["reference"]), verdict, html.escape(t["why"])])
    rep.body.append(table(["run", "the same run as", "states and thrusts", "why they must be"], rows, "text"))


def crosstool_section(rep: Report) -> None:
    rep.section("crosstool", "Cross-tool: Rust plant, MuJoCo, the FMU in fmpy, libcosim and ecos")
    importers_table(rep, rep.results / "fmu" / "crosstool.json")
    rep.p("What the test suite asserts beyond this run (<code>make test</code>; the figures of the "
          "last full run are in README's MuJoCo section):")
    rep.body.append(table(["check", "bound the test holds", "test"], [
        ["<code>fmpy validate</code> on both FMUs", "no problems found",
         "<code>tests/python/test_fmu_validate.py</code>"],
        ["the importers above, Case I and II", "the same ties, bit for bit",
         "<code>tests/python/test_fmu_{closed_loop,libcosim,ecos,ssp}.py</code>"],
        ["MuJoCo <code>matched</code> + <code>etqmpc.fmu</code> against <code>uuv_plant.fmu</code> + "
         "<code>etqmpc.fmu</code>, Case I", "RMS position difference below 5 cm; docked within 5 cm",
         "<code>tests/python/test_mujoco_closed_loop.py</code>"],
        ["MuJoCo <code>matched</code> against the Rust RK4 model, open loop, re-synchronised every 1 s",
         "Case I below 15 cm and 3 deg at timestep 0.01 s, Case II (with its current force) below "
         "0.6 cm and 1.5 deg at 0.002 s; 4x smaller at 0.002 s than at 0.01 s",
         "<code>tests/python/test_mujoco_matched_rust.py</code>"],
        ["MuJoCo <code>fluid</code> without drag against Kirchhoff's 6-DOF equations (an independent "
         "integration)", "below 0.05 at timestep 0.002 s, 4x smaller than at 0.01 s",
         "<code>tests/python/test_mujoco_added_mass.py</code>"],
        ["MuJoCo, both fidelities: in a sea current as in still water; a docking with the HOV and the "
         "water moving as at rest", "the same relative motion to 1e-9",
         "<code>tests/python/test_mujoco_current.py</code>"],
        ["MuJoCo <code>fluid</code> + <code>etqmpc.fmu</code>, Case I and II, Case I in a sea current; "
         "<code>matched</code>, Case II",
         "docked within 5 cm, |thrust| at most 500 N, roll and pitch below 10 deg, no solver failure",
         "<code>tests/python/test_mujoco_closed_loop.py</code>"],
    ], "text"))
    d = rep.results / "mujoco_case2"
    s = load_json(d / "summary.json")
    traj = d / "trajectory.csv"
    rust = rep.results / "case2" / "etqmpc.csv"
    if s and traj.exists():
        verdict = "docked" if s.get("docked") else "<b>not docked</b>"
        rep.p(f"This run: the controller FMU ({html.escape(str(s.get('controller')))}) against the MuJoCo "
              f"{html.escape(str(s.get('fidelity')))} plant, Case {s.get('case')}: {verdict}"
              f" ({html.escape(str(s.get('dock_reason', '')))}); max roll {fmt(s.get('max_roll_deg'))} deg, "
              f"pitch {fmt(s.get('max_pitch_deg'))} deg.")
        m = load_csv(traj)
        fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
        r = load_csv(rust) if rust.exists() else None
        for ax, n in zip(axes.flat, ["x", "y", "z", "psi"]):
            ax.plot(m["t"], m[f"ref_{n}"], "--", color=COLORS["ref"], label="reference")
            if r is not None:
                ax.plot(r["t"], r[n], color=COLORS["etqmpc"], label="Rust plant (etqmpc dock)")
            ax.plot(m["t"], m[n], color="tab:purple", label=f"MuJoCo {s.get('fidelity')} + FMU")
            ax.set_ylabel(f"{n} ({UNITS[n]})")
        if "roll" in m:
            axes[1, 1].plot(m["t"], m["roll"], ":", color="tab:brown", label="MuJoCo roll (rad)")
            axes[1, 1].set_ylabel("psi, roll (rad)")
        axes[0, 0].legend(loc="best")
        axes[1, 1].legend(loc="best")
        for ax in axes[1]:
            ax.set_xlabel("time t (s)")
        fig.suptitle(f"Case {s.get('case')}: ETQMPC on the Rust plant and on MuJoCo {s.get('fidelity')}")
        fig.tight_layout()
        rep.fig(fig, "mujoco_vs_rust", "The same controller on the Rust nominal plant (<code>etqmpc dock "
                "--case 2</code>) and on the MuJoCo plant through the FMU.")
    if s:
        keys = [k for k, v in s.items() if isinstance(v, (int, float, str, bool)) and k != "render_note"]
        rep.p("This run's MuJoCo closed loop (<code>plant_mujoco dock --case 2 --fidelity fluid</code>, "
              f"{html.escape(str(d))}):")
        rep.body.append(table(["quantity", "value"], [[k, s[k]] for k in keys]))
        if s.get("render_note"):
            rep.p(f"Renders: {html.escape(str(s['render_note']))}")
    else:
        rep.body.append(f'<p class="missing">MuJoCo closed loop not produced in this run '
                        f"({html.escape(str(d))}/summary.json missing).</p>")
    shown = 0
    for name in ("start", "middle", "capture"):
        p = d / f"{name}.png"
        if p.exists():
            rep.image(p, f"MuJoCo, this run: {name}", f"mujoco_case2_{name}.png")
            shown += 1
    if not shown:
        rep.p("No renders from this run (they need <code>MUJOCO_GL=egl</code> or osmesa); the renders "
              "kept in the repository:")
    for src, cap in ((ROOT / "docs/mujoco_matched_case1_capture.png", "MuJoCo matched, Case I: capture"),
                     (ROOT / "docs/mujoco_fluid_case2_capture.png", "MuJoCo fluid, Case II: capture")):
        if src.exists():
            rep.image(src, cap + " (from docs/)", src.name)


def study_section(rep: Report) -> None:
    rows = []
    for case in (1, 2):
        s = load_json(rep.results / f"study{case}" / "study.json")
        for r in (s or {}).get("rows", []):
            m = r["metrics"]
            rows.append([f"Case {case}", html.escape(str(r["variant"])), r["controller"], m.get("solves"),
                         m.get("mse_position_mean"), m.get("mse_velocity_mean"),
                         m.get("final_position_error"), m.get("thrust_total_variation")])
    if rows:
        rep.section("study", "Design study: quantizer frame, input-rate weight, trigger weight")
        rep.body.append(table(["case", "variant", "controller", "solves", "pos MSE", "vel MSE",
                               "final pos err (m)", "thrust TV (N)"], rows))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", type=Path, default=Path("results"))
    ap.add_argument("--bench", type=Path, default=Path("target/bench/summary.json"))
    ap.add_argument("--reliability", type=Path, default=None,
                    help="default: <results>/reliability/reliability.json")
    ap.add_argument("--out", type=Path, default=None, help="default: <results>/report.html")
    a = ap.parse_args(argv)
    out = a.out or a.results / "report.html"
    rel = a.reliability or a.results / "reliability" / "reliability.json"
    t0 = time.monotonic()
    log(f"reading {a.results}/, writing {out}")
    rep = Report(a.results, out)
    summaries = {}
    for case in (1, 2):
        s = case_section(rep, case)
        if s:
            summaries[case] = s
    rep.section("table3", "Table 3: solves and computing improvement, ours beside the paper's")
    if summaries:
        rep.body.append(table3(summaries))
        rep.p("Computing improvement = (solves<sub>MPC</sub> / solves<sub>ETQMPC</sub> − 1) × 100 %.")
    rep.section("differences", "Where we differ from the paper, and why")
    rep.body.append(DIFFERENCES)
    study_section(rep)
    log("cross-tool section")
    crosstool_section(rep)
    bench_section(rep, a.bench)
    reliability_section(rep, rel)
    durs = sorted({round(s["steps"] * s["dt"], 3) for s in summaries.values()})
    dur = " / ".join(f"{d:g} s" for d in durs) or "20 s"
    intro = ("<p>Event-triggered quantized NMPC (ETQMPC) docking a UUV with a moving HOV, after Ni et al., "
             "<i>Symmetry</i> 16(10):1392, 2024: our runs of the paper's two cases with ETQMPC, MPC "
             f"(a solve every tick) and backstepping (BSC), {dur} at 0.01 s, quantized absolute "
             "feedback unless a row says <i>exact</i>. Figure numbers refer to the paper.</p>")
    rep.write("ETQMPC docking: report", intro)
    log(f"wrote {out} ({len(list(rep.files.glob('*.png')))} images) in {time.monotonic() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
