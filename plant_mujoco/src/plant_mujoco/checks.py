"""Checks of user input shared by the configs, the command line and fmu/examples/.

The project's rule: bad input gets a clear error that names the field (or flag, or file)
and what is allowed, before anything runs, never a traceback. Both checks raise
ValueError, which the command line reports as a user error (exit status 2).
"""

from __future__ import annotations

import dataclasses
import numbers
import os
from pathlib import Path

import numpy as np


def _is_real(v) -> bool:
    # bool is an int to Python, but True as a time step or a speed is a mistake.
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


#: Field annotation -> (test, what the message says is allowed).
_KINDS = {
    "bool": (lambda v: isinstance(v, (bool, np.bool_)), "True or False"),
    "int": (lambda v: isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_)), "an integer"),
    "float": (_is_real, "a real number"),
    "str": (lambda v: isinstance(v, str), "a string"),
}


def _real_sequence(v) -> bool:
    return not isinstance(v, (str, bytes)) and hasattr(v, "__iter__") and all(_is_real(x) for x in v)


def check_field_types(config, prefix: str = "") -> None:
    """The types of a config dataclass's bool, int, float, str and tuple[float, ...] fields,
    read from their annotations (text, under ``from __future__ import annotations``), so a
    new field is checked too. The range checks of each ``validate`` come after this one: a
    string there would raise numpy's TypeError, which names no field."""
    for f in dataclasses.fields(config):
        kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
        value = getattr(config, f.name)
        if kind in _KINDS:
            ok, what = _KINDS[kind]
        elif kind.startswith("tuple[float"):
            ok, what = _real_sequence, "a sequence of real numbers"
        else:
            continue  # paths, nested configs: checked by their own validate
        if not ok(value):
            raise ValueError(f"{prefix}{f.name} must be {what}, got {value!r}")


def prepare_output(path, flag: str, folder: bool) -> Path:
    """Makes sure a run can write `path` (a folder when `folder`, else a file) BEFORE it
    runs, creating the folder (a file's parent folder) as needed: a bad --out found when
    the results are written would lose the run. The error names `flag` and the path."""
    path = Path(path)
    where = path if folder else path.parent
    if not folder and path.is_dir():
        raise ValueError(f"{flag} {path}: is a folder; needs the name of a file to write")
    try:
        where.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        # mkdir says "File exists" or "Not a directory" when a file is in the way: name it.
        blocker = next((p for p in (where, *where.parents) if p.exists()), None)
        if blocker is not None and not blocker.is_dir():
            raise ValueError(f"{flag} {path}: {blocker} is a file, not a folder") from None
        raise ValueError(f"{flag} {path}: cannot create the folder {where} ({e.strerror})") from None
    if not os.access(where, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ValueError(f"{flag} {path}: not writable")
    return path
