#!/usr/bin/env python3
"""Browser check of the demo's report (issue #8, part of `make test`).

    .venv/bin/python report/check_report.py [--bin target/release/etqmpc] [--screenshot target/report.png]

1. A small demo on short inputs into a temporary results folder: `etqmpc dock --config` for
   Case I and II with a 2 s duration (every controller), `etqmpc sweep` with two sigmas per case, a 2-seed
   `etqmpc reliability` (no benchmark: its section says so), and 2 s of Case I in every FMU
   importer (`fmu/examples/crosstool.py`, tied to the Case I run).
2. `report/make_report.py` on that folder; its cross-tool section must show all six ties of the
   importer runs as bit for bit.
3. Headless Chromium opens a copy of report.html (file:// URL, same folder, so the same relative
   image paths) with a script appended that, after the load event, writes a verdict into the DOM:
   how many <img> there are and which have naturalWidth == 0 (broken). `--dump-dom` prints the DOM;
   the check passes when every image loaded and there are as many as report.html references.
4. A screenshot of report.html at 1280x2000 is saved (default target/report.png).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VERDICT_JS = """
<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var broken = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); })
                   .map(function (i) { return i.getAttribute('src'); });
  var d = document.createElement('pre');
  d.id = 'verdict';
  d.textContent = 'VERDICT images=' + imgs.length + ' broken=' + broken.length +
                  (broken.length ? ' [' + broken.join(' ') + ']' : '') + ' END';
  document.body.appendChild(d);
});
</script>
"""


def log(msg: str) -> None:
    print(f"[report-check] {msg}", flush=True)


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        p = shutil.which(name)
        if p:
            return p
    sys.exit("report-check: no chromium found (Debian: apt-get install -y chromium)")


def browser(args: list[str], profile: Path, timeout: int = 120) -> subprocess.CompletedProcess:
    cmd = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars",
           "--allow-file-access-from-files", f"--user-data-dir={profile}", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def run(cmd: list[str]) -> None:
    log("$ " + " ".join(cmd))
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=str(ROOT / "target/release/etqmpc"))
    ap.add_argument("--screenshot", type=Path, default=ROOT / "target/report.png")
    ap.add_argument("--keep", type=Path, default=None, help="write the short demo here instead of a temp dir")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="etqmpc-report-"))
    res = a.keep or tmp / "results"
    res.mkdir(parents=True, exist_ok=True)
    try:
        log(f"short demo (2 s runs, 2 sigmas) into {res}")
        for case in (1, 2):
            cfg = tmp / f"case{case}.toml"
            cfg.write_text(f"case = {case}\nduration = 2.0\n")
            run([a.bin, "dock", "--config", str(cfg), "--controller", "all", "--out", str(res / f"case{case}")])
            run([a.bin, "sweep", "--config", str(cfg), "--sigma", "0.006,0.02",
                 "--out", str(res / f"sweep{case}")])
        run([a.bin, "reliability", "--config", str(tmp / "case2.toml"), "--seeds", "2", "--loss", "0,0.1",
             "--latency", "0", "--bandwidth", "none", "--out", str(res / "reliability")])
        run([sys.executable, str(ROOT / "fmu/examples/crosstool.py"), "--duration", "2",
             "--rust-csv", str(res / "case1" / "etqmpc.csv"), "--out", str(res / "fmu")])
        log("report generator")
        subprocess.run([sys.executable, str(ROOT / "report/make_report.py"), "--results", str(res),
                        "--bench", str(tmp / "no-bench/summary.json")], check=True)
        report = res / "report.html"
        page = report.read_text()
        ties = page.count("<td>bit for bit</td>")
        if ties != 6 or "<b>different</b>" in page:
            log(f"FAIL: the cross-tool section shows {ties} of the 6 importer ties as bit for bit")
            return 1
        expected = len(re.findall(r"<img\b", page))
        check = res / "report_check.html"
        check.write_text(page.replace("</body>", VERDICT_JS + "</body>"))
        log(f"headless chromium: {check.as_uri()} ({expected} <img> in report.html)")
        out = browser(["--virtual-time-budget=10000", "--dump-dom", check.as_uri()], tmp / "profile")
        m = re.search(r"VERDICT images=(\d+) broken=(\d+)(.*?) END", out.stdout)
        if not m:
            log(f"no verdict in the DOM (chromium rc {out.returncode}); stderr tail:\n{out.stderr[-2000:]}")
            return 1
        n, broken = int(m.group(1)), int(m.group(2))
        log(f"verdict: {n} images, {broken} broken{m.group(3)}")
        a.screenshot.parent.mkdir(parents=True, exist_ok=True)
        shot = browser([f"--screenshot={a.screenshot.resolve()}", "--window-size=1280,2000",
                        "--virtual-time-budget=10000", report.as_uri()], tmp / "profile2")
        if not a.screenshot.exists():
            log(f"screenshot failed (rc {shot.returncode}): {shot.stderr[-2000:]}")
            return 1
        log(f"screenshot {a.screenshot}")
        if broken or n != expected or n < 18:
            log(f"FAIL: {broken} broken, {n} loaded of {expected} referenced (need >= 18: 16 figures, 2 renders)")
            return 1
        log(f"PASS: all {n} images loaded")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
