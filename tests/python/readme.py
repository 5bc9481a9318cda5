"""Shared by the tests that hold README.md to this build: its sections, and whether a figure
printed there is a measured value rounded as printed."""

import re

from fmu_common import ROOT


def section(heading):
    """The text of README.md's `## heading` section, up to the next `## ` heading."""
    text = (ROOT / "README.md").read_text()
    assert f"## {heading}\n" in text, f"README.md has no section `## {heading}`"
    return text.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]


def table_row(text, first_cell):
    """The cells after the first of the table row of `text` whose first cell is `first_cell`."""
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0] == first_cell:
            return cells[1:]
    raise AssertionError(f"README.md has no table row `| {first_cell} |`")


def number(cell):
    """The first decimal number of a table cell ("7.3 mm" -> "7.3")."""
    m = re.match(r"-?[0-9.]+(?:e-?[0-9]+)?", cell.strip())
    assert m, f"no number in README cell {cell!r}"
    return m.group(0)


def rounds_to(printed, value):
    """Whether `value` rounds to the decimal `printed` at the digits printed: within half a
    unit of its last digit ("7.3" holds 7.25..7.35, "1.16e-5" 1.155e-5..1.165e-5). A bare
    "0" stands for a value below 0.01 of the unit."""
    if printed == "0":
        return abs(value) < 0.01
    mantissa, _, exp = printed.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    half_ulp = 0.5 * 10.0 ** (-decimals + (int(exp) if exp else 0))
    return abs(value - float(printed)) <= half_ulp * (1 + 1e-9)
