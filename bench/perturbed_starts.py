"""A controller setting against the default over perturbed starts of a docking case.

One Case I run is no guide to a setting's tracking: a tiny change of the plan moves
the trigger decisions, and the quantized run then takes another, equally valid path
(docs/performance.md). So the comparison is over starts drawn around the case's own
`uuv0` (uniform within 0.2 m in x and y, 0.1 m in z and 0.1 rad in heading; seed 7 by
default), each run twice with the `etqmpc` CLI, once as the case is (with the `--base`
fields) and once with the `--set` fields too; it prints, per controller, the ratio with / without of the position and
velocity MSE (median, range, how often it is below 1), the solve counts, the largest
final position error and the per-solve median time ratio.

With `--bin-base OTHER` the default runs use another build of the CLI: a change to the
code (this build, `--bin`) against, say, main's, with or without `--set`.

Usage: python bench/perturbed_starts.py --set controller.nmpc.rti=true [--set ...]
       [--base controller.nmpc.horizon=20 ...] [--case 1] [--starts 16] [--seed 7] [--controller etqmpc] [--exact]
       [--bin target/release/etqmpc] [--bin-base OTHER] [--json FILE]
Values are TOML (`true`, `10`, `1e-3`, `"clarabel"`); a field path's last part is the key
in the table its earlier parts name.
"""

import argparse
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_BIN = os.path.join(HERE, "..", "target", "release", "etqmpc")
# Half-widths of the uniform draw around uuv0: x, y, z (m) and heading (rad).
SPREAD = (0.2, 0.2, 0.1, 0.1)


def setting(text):
    """`a.b.c=value` as (("a", "b"), "c", "value"); argparse type."""
    path, eq, value = text.partition("=")
    parts = path.split(".")
    if not eq or not value or not all(parts):
        raise argparse.ArgumentTypeError(f"--set wants FIELD.PATH=VALUE, got `{text}`")
    return tuple(parts[:-1]), parts[-1], value


def starts(base, count, seed):
    """`count` initial states drawn around `base` (8 numbers), reproducibly from `seed`."""
    rng = random.Random(seed)
    out = []
    for _ in range(count):
        x0 = list(base)
        for i, half in enumerate(SPREAD):
            x0[i] += rng.uniform(-half, half)
        out.append(x0)
    return out


def scenario_toml(case, uuv0, sets):
    """A scenario file: the case, its start `uuv0` and the `sets` fields."""
    lines = [f"case = {case}", "uuv0 = [" + ", ".join(repr(float(v)) for v in uuv0) + "]"]
    tables = {}
    for table, key, value in sets:
        if not table:
            lines.append(f"{key} = {value}")
        else:
            tables.setdefault(".".join(table), []).append(f"{key} = {value}")
    for name, rows in tables.items():
        lines += [f"[{name}]", *rows]
    return "\n".join(lines) + "\n"


def run(binary, toml, controller, exact, work):
    """One `etqmpc dock` run of the scenario text; its summary's controller rows."""
    fd, path = tempfile.mkstemp(suffix=".toml", dir=work)
    with os.fdopen(fd, "w") as f:
        f.write(toml)
    out = path[:-5]
    argv = [binary, "dock", "--config", path, "--controller", controller, "--out", out]
    if exact:
        argv.append("--exact")
    done = subprocess.run(argv, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"etqmpc dock failed ({done.returncode}): {done.stderr.strip()}")
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)["controllers"]


def compare(pairs):
    """Per controller, the with / without figures over the (base, changed) run pairs."""
    rows = {}
    for name in pairs[0][0]:
        base = [p[0][name] for p in pairs]
        new = [p[1][name] for p in pairs]

        def ratio(key, b=base, n=new):
            return [y[key] / x[key] if x[key] > 0 else float("nan") for x, y in zip(b, n)]

        pos = ratio("mse_position_mean")
        rows[name] = {
            "mse_position_ratio": spread(pos),
            "mse_position_ratio_below_1": sum(r < 1 for r in pos),
            "mse_velocity_ratio": spread(ratio("mse_velocity_mean")),
            "solves": {"default": median([b["solves"] for b in base]),
                       "changed": median([n["solves"] for n in new])},
            "final_position_error_max": {"default": max(b["final_position_error"] for b in base),
                                         "changed": max(n["final_position_error"] for n in new)},
            "solver_failures": {"default": sum(b["solver_failures"] for b in base),
                                "changed": sum(n["solver_failures"] for n in new)},
            "solve_time_median_ratio": spread([y["solve_time_us"]["median"] / x["solve_time_us"]["median"]
                                               for x, y in zip(base, new) if x["solves"] and y["solves"]]),
        }
    return rows


def median(values):
    return statistics.median(values) if values else float("nan")


def spread(values):
    """Median, min and max (NaN where there is nothing)."""
    values = [v for v in values if v == v]
    if not values:
        return {"median": float("nan"), "min": float("nan"), "max": float("nan")}
    return {"median": median(values), "min": min(values), "max": max(values)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", dest="sets", type=setting, action="append", default=[],
                    help="FIELD.PATH=VALUE (TOML value) changed against the case as it is")
    ap.add_argument("--base", dest="base", type=setting, action="append", default=[],
                    help="FIELD.PATH=VALUE (TOML value) set in both runs")
    ap.add_argument("--case", type=int, choices=(1, 2), default=1)
    ap.add_argument("--starts", type=int, default=16)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--controller", default="etqmpc", choices=("etqmpc", "mpc", "bsc"))
    ap.add_argument("--exact", action="store_true", help="exact (unquantized) feedback")
    ap.add_argument("--bin", default=DEFAULT_BIN)
    ap.add_argument("--bin-base", default=None, help="the build the default runs use (default: --bin)")
    ap.add_argument("--json", default=None, help="also write the figures here")
    args = ap.parse_args(argv)
    if not 1 <= args.starts <= 1000:
        ap.error(f"--starts must be in [1, 1000], got {args.starts}")
    for flag, path in (("--bin", args.bin), ("--bin-base", args.bin_base)):
        if path is not None and not os.access(path, os.X_OK):
            ap.error(f"{flag} `{path}` is not an executable (build it: make build)")
    if not args.sets and args.bin_base is None:
        ap.error("nothing to compare: give --set FIELD.PATH=VALUE, --bin-base OTHER, or both")
    bin_base = args.bin_base or args.bin
    for table, key, _ in args.base + args.sets:
        if not table and key in ("case", "uuv0"):
            ap.error(f"--set {key}: the script sets `{key}` itself (--case; starts drawn around uuv0)")
    # Both cases start the UUV at X = 0 (SPEC §9).
    base0 = [0.0] * 8
    pairs = []
    with tempfile.TemporaryDirectory() as work:
        for x0 in starts(base0, args.starts, args.seed):
            pairs.append(tuple(run(binary, scenario_toml(args.case, x0, sets), args.controller, args.exact, work)
                               for binary, sets in ((bin_base, args.base), (args.bin, args.base + args.sets))))
    rows = compare(pairs)
    def joined(sets):
        return ", ".join(".".join((*t, k)) + "=" + v for t, k, v in sets)

    change, base = joined(args.sets), joined(args.base) or "the case as it is"
    if args.bin_base is not None:
        change = ", ".join(filter(None, (f"build {args.bin}", change)))
        base += f", build {args.bin_base}"
    print(f"Case {args.case}{' (exact feedback)' if args.exact else ''}, {args.starts} starts "
          f"(seed {args.seed}): {change} against {base}")
    for name, r in rows.items():
        p, v = r["mse_position_ratio"], r["mse_velocity_ratio"]
        t = r["solve_time_median_ratio"]
        print(f"  {name}: position MSE ratio {p['median']:.3f} ({p['min']:.2f}-{p['max']:.2f}), below 1 in "
              f"{r['mse_position_ratio_below_1']} of {args.starts}; velocity MSE ratio {v['median']:.3f}; "
              f"solves {r['solves']['default']:g} -> {r['solves']['changed']:g}; final position error "
              f"max {r['final_position_error_max']['default']:.3g} -> {r['final_position_error_max']['changed']:.3g} m;"
              f" per-solve median time ratio {t['median']:.2f}; failures {r['solver_failures']['default']}"
              f" -> {r['solver_failures']['changed']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"case": args.case, "starts": args.starts, "seed": args.seed, "set": change, "base": base,
                       "exact": args.exact, "controllers": rows}, f, indent=1)
    return rows


if __name__ == "__main__":
    sys.exit(0 if main() is not None else 1)
