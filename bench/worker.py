"""The JSON-lines protocol every solver process speaks (ours in Rust speaks it too).

Request: `{"n": 5, "mode": "sqp", "start": 0, "count": 20}`: run replay solves
start..start+count of horizon N, warm-started from this process's own previous
solve (start = 0: a fresh, cold solver). Answer: `{"times_us": [...],
"iterations": [...], "converged": [...], "u": [[flat plan], ...]}`. Other requests
carry an `"op"` and are tool-specific. The first line out is `{"ready": true}`.
"""

import json
import os
import sys
import traceback

# The protocol owns the original stdout; everything else written to fd 1 (acados'
# code generation and compiler, warnings of C libraries) goes to stderr.
PROTOCOL = os.fdopen(os.dup(1), "w")
os.dup2(2, 1)
sys.stdout = sys.stderr


def load_problems(paths):
    problems = {}
    for path in paths:
        with open(path) as f:
            p = json.load(f)
        problems[p["n"]] = p
    return problems


def serve(handle, ready_info=None):
    """Answer requests from stdin with `handle(request) -> dict` until EOF."""
    out = PROTOCOL
    print(json.dumps({"ready": True, **(ready_info or {})}), file=out, flush=True)
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            answer = handle(json.loads(line))
        except Exception as e:  # reported to the harness, which stops
            answer = {"error": f"{type(e).__name__}: {e}", "trace": traceback.format_exc()}
        print(json.dumps(answer), file=out, flush=True)


class Replay:
    """Bookkeeping of one (N, mode) solver: the next expected solve index."""

    def __init__(self, solver):
        self.solver = solver
        self.next = 0

    def check(self, start):
        if start != self.next:
            raise ValueError(f"blocks must be consecutive: expected {self.next}, got {start}")
