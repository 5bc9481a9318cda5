"""fmpy's validation of both packed FMUs: the model description and the binary."""

import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import fmpy_closed_loop
from fmu_common import fmu_path


@pytest.mark.parametrize("name", ["etqmpc", "uuv_plant"])
def test_fmpy_validate_finds_no_problems(name):
    path = fmu_path(name)
    assert validate_fmu(str(path)) == []
    # The command line users run, and what it prints.
    cli = Path(sys.executable).parent / "fmpy"
    out = subprocess.run([str(cli), "validate", str(path)],
                         capture_output=True, text=True, check=True)
    assert "No problems found." in out.stdout, out.stdout + out.stderr


def test_controller_variables_are_those_of_spec_section_10():
    md = read_model_description(str(fmu_path("etqmpc")))
    by = {v.name: v for v in md.modelVariables}
    state = ["x", "y", "z", "psi", "u", "v", "w", "r"]
    inputs = [f"uuv.{n}" for n in state] + [f"hov.{n}" for n in ["x", "y", "z", "psi", "u", "v"]]
    outputs = ([f"thrust[{i}]" for i in range(1, 7)] + [f"tau.{n}" for n in "XYZN"]
               + [f"ref.{n}" for n in state] + ["triggered", "solves", "transmissions", "solverFailures"])
    params = ["controller", "Ts", "N", "sigma", "Td", "thrustMax", "quant.xmin", "quant.delta",
              "quantize", "quant.frame"]
    for n in inputs:
        assert by[n].causality == "input" and by[n].type == "Real", n
    for n in outputs:
        assert by[n].causality == "output", n
    for n in params:
        assert by[n].causality == "parameter", n
    assert by["triggered"].type == "Boolean" and by["solves"].type == "Integer"
    assert by["N"].type == "Integer" and by["quantize"].type == "Boolean"
    # The examples' SPEC §9 dock is the FMU's default dock, bit for bit.
    dock = [float(by[f"hov.{n}"].start) for n in ["x", "y", "z", "psi", "u", "v"]]
    assert dock == [*fmpy_closed_loop.DOCK_POSE0, *fmpy_closed_loop.DOCK_UV]
    assert md.coSimulation.modelIdentifier == "etqmpc"
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
