"""The SSP package target/fmu/docking.ssp (`make fmu`): a valid SSP 1.0 system whose
connectors are the FMUs' variables, run by fmpy's, libcosim's and ecos's SSP loaders, each
equal bit for bit to the same tool's hand-wired Jacobi loop (tests/python/test_fmu_libcosim.py
and test_fmu_ecos.py tie those to each other and to the Rust run)."""

import zipfile

import pytest
from fmpy import read_model_description
from fmpy.ssp.ssd import find_components, get_connections, read_ssd

import ecos_closed_loop
import fmpy_closed_loop
import libcosim_closed_loop
import ssp_closed_loop
from fmu_common import FMU_DIR, assert_same_run, fmu_path

SSP = FMU_DIR / "docking.ssp"


@pytest.fixture(scope="module")
def ssp():
    fmu_path("etqmpc"), fmu_path("uuv_plant")
    assert SSP.is_file(), f"{SSP} is missing: run `make fmu`"
    return SSP


def test_package_is_valid_ssp_wired_from_outputs_to_inputs(ssp, tmp_path):
    ssd = read_ssd(str(ssp), validate=True)  # the SSP 1.0 schema, as fmpy ships it
    components = {c.name: c for c in find_components(ssd.system)}
    assert set(components) == {"controller", "plant"}
    with zipfile.ZipFile(ssp) as z:
        for c in components.values():
            packed = z.read(c.source)
            # The package holds the FMUs `make fmu` packed just before it.
            assert packed == (FMU_DIR / c.source.split("/", 1)[1]).read_bytes(), c.source
            (tmp_path / c.name).write_bytes(packed)
            md = read_model_description(str(tmp_path / c.name))
            variables = {v.name: v for v in md.modelVariables}
            for conn in c.connectors:
                v = variables.get(conn.name)
                assert v is not None, f"{c.name} has no variable {conn.name}"
                assert v.causality == conn.kind, (c.name, conn.name, v.causality, conn.kind)
    pairs = {(a.parent.name, a.name, b.parent.name, b.name) for a, b in get_connections(ssd.system)}
    kind = {(c.name, k.name): k.kind for c in components.values() for k in c.connectors}
    for a_comp, a, b_comp, b in pairs:
        assert (kind[a_comp, a], kind[b_comp, b]) == ("output", "input"), (a_comp, a, b_comp, b)
    state = fmpy_closed_loop.STATE
    assert pairs == ({("plant", n, "controller", f"uuv.{n}") for n in state}
                     | {("controller", n, "plant", n) for n in fmpy_closed_loop.THRUST})


# Each tool's SSP runner, and the same tool's hand-wired Jacobi loop it must equal.
HAND_WIRED = {
    "fmpy": lambda case: fmpy_closed_loop.run(FMU_DIR, case=case, jacobi=True, moving_dock=False,
                                              ns_clock=False),
    "libcosim": lambda case: libcosim_closed_loop.run(FMU_DIR, case=case),
    "ecos": lambda case: ecos_closed_loop.run(FMU_DIR, case=case),
}


@pytest.mark.parametrize("tool", sorted(HAND_WIRED))
@pytest.mark.parametrize("case", [1, 2])
def test_each_tool_runs_the_package_as_its_hand_wired_loop(ssp, tool, case):
    packaged = ssp_closed_loop.RUNNERS[tool](ssp, case=case)
    assert_same_run(packaged, HAND_WIRED[tool](case))
    assert packaged.docking_error() < 0.03  # the docking tolerance of test_fmu_libcosim.py
