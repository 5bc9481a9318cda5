"""The README's "Import the FMU" snippets run as written and print what it says."""

import re
import subprocess
import sys

import pytest

from fmu_common import ROOT, fmu_path
from readme import section


def _snippets():
    return re.findall(r"```python\n(.*?)```", section("Import the FMU"), flags=re.S)


@pytest.mark.parametrize("index, expected", [(0, "[740]"), (1, "[1666]"), (2, "1662"), (3, "[1662, 1666, 1662]")])
def test_readme_snippet_runs(index, expected):
    fmu_path("etqmpc"), fmu_path("uuv_plant")  # libcosim would crash on a missing file
    code = _snippets()[index]
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.splitlines()[0] == expected, out.stdout
