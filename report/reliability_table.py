"""The README's link table from `etqmpc reliability` outputs, one per quantizer frame.

    python3 report/reliability_table.py absolute=results/reliability/reliability.json \
        dock_relative=results/reliability_dock_relative/reliability.json

prints a Markdown table: one row per link setting, per frame and controller the share of
runs docked, the median final position error and the mean bits per second.
"""

from __future__ import annotations

import json
import sys


def cell_text(c: dict) -> str:
    return (f"{100 * c['success_rate']:.0f} %, {1e3 * c['position_error_median']:.1f} mm, "
            f"{c['bits_per_second_mean']:.0f}")


def table(frames: list[tuple[str, dict]]) -> str:
    settings: list[str] = []
    cells: dict[tuple[str, str, str], dict] = {}
    runs: dict[str, int] = {}
    for frame, r in frames:
        for c in r["cells"]:
            if c["case"] not in settings:
                settings.append(c["case"])
            cells[(c["case"], frame, c["controller"])] = c
            runs[c["case"]] = c["runs"]
    controllers = ["etqmpc", "mpc"]
    head = ["link setting (runs)"] + [f"{ctl.upper() if ctl == 'mpc' else 'ETQMPC'} {frame}"
                                      for frame, _ in frames for ctl in controllers]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in settings:
        row = [f"{s} ({runs[s]})"]
        for frame, _ in frames:
            for ctl in controllers:
                c = cells.get((s, frame, ctl))
                row.append(cell_text(c) if c else "")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    frames = []
    for arg in argv:
        name, _, path = arg.partition("=")
        if not path:
            print(f"reliability_table: arguments are FRAME=PATH, got {arg!r}", file=sys.stderr)
            return 2
        with open(path) as f:
            frames.append((name, json.load(f)))
    if not frames:
        print(__doc__, file=sys.stderr)
        return 2
    print(table(frames))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
