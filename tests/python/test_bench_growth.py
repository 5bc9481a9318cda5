"""The paired growth figure of `make bench` (`bench/harness.py::paired_growth`,
issue #6) against a scripted solver process: which replays it asks for, in which
order, and that the ratio it reports is the counted solves' and cancels a load
that changes from pass to pass."""

import pathlib
import sys
import types

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
# The harness imports the CasADi evaluator at the top; this venv has no CasADi,
# and `paired_growth` does not use it.
sys.modules.setdefault("ocp", types.ModuleType("ocp"))
import harness  # noqa: E402

WARMUP, COUNT = 6, 10
# Per-solve time of each horizon on an idle machine (us).
BASE = {5: 20.0, 100: 560.0}


class ScriptedProc:
    """Answers like `etqmpc-bench serve`: the warm-up solves (more than half)
    take 1 s whatever the horizon, so that counting them gives a ratio of 1;
    every pass runs under a heavier load than the one before."""

    def __init__(self):
        self.asked = []

    def ask(self, req):
        self.asked.append(req)
        load = 1.0 + 0.5 * ((len(self.asked) - 1) // 2)
        t = BASE[req["n"]] * load
        return {"times_us": [1e6] * WARMUP + [t] * (req["count"] - WARMUP)}


def test_paired_growth_times_whole_replays_back_to_back_in_alternating_order():
    proc = ScriptedProc()
    g = harness.paired_growth(proc, 5, 100, COUNT, WARMUP, passes=3)
    # Whole replays from the start (a fresh solver each), the order alternating
    # per pass, SQP's three passes then RTI's.
    assert all(r["start"] == 0 and r["count"] == COUNT for r in proc.asked)
    order = [(r["mode"], r["n"]) for r in proc.asked]
    one_mode = [5, 100, 100, 5, 5, 100]
    assert order == [("sqp", n) for n in one_mode] + [("rti", n) for n in one_mode]
    for mode in ("sqp", "rti"):
        d = g[mode]
        # The load grows from pass to pass and cancels within each: every pass
        # gives exactly 560 / 20 (rounding only; a warm-up solve counted, or the
        # two medians taken from different passes, gives another number).
        assert len(d["ratio_passes"]) == 3
        assert all(abs(r - 28.0) < 1e-12 for r in d["ratio_passes"])
        assert abs(d["ratio_median"] - 28.0) < 1e-12
        assert set(d["median_us"]) == {"5", "100"}
    assert (g["short"], g["long"], g["passes"]) == (5, 100, 3)
