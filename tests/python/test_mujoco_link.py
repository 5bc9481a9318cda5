"""The acoustic link in the fmpy master: `plant_mujoco dock --loss/--burst/--latency/--bandwidth`
sets the controller FMU's `link.*` parameters (the link of controller::link runs inside the FMU,
the same code as the Rust scenario runner's; fmu/tests checks that the two agree bit for bit)."""

import json
import math

import numpy as np
import pytest

from fmu_common import fmu_path
from plant_mujoco.cli import main
from plant_mujoco.controller_fmu import LINK_REALS, ControllerFmu, FmuError
from plant_mujoco.hov import HovMotion
from plant_mujoco.master import DockRunConfig, LinkConfig, dock_inputs, run_dock, summarize


@pytest.fixture(scope="module")
def lossy_case1():
    # 10 % independent loss, no latency: issue #7's headline setting. (With latency the
    # MuJoCo plant does not dock: the roll-forward on the nominal model does not know the
    # cradle's contact forces; README, "Reliability".)
    link = LinkConfig(loss=0.1, seed=3)
    return summarize(run_dock(DockRunConfig(fmu=fmu_path("etqmpc"), case=1, fidelity="matched", link=link)))


def test_a_lossy_link_still_docks(lossy_case1):
    s = lossy_case1
    print({k: s[k] for k in ("docked", "final_position_error", "link_messages_lost", "link_bits_per_second",
                             "rejected_samples", "solves")})
    assert s["completed"] and s["docked"] and s["final_position_error"] < 0.05
    # 10 % of 2000 messages lost: 140-260 is +-4.5 sigma of a binomial(2000, 0.1); a master
    # that never set the parameters would report 0.
    assert 140 <= s["link_messages_lost"] <= 260
    # Every tick without an arrival is a lost sample for the controller.
    assert s["rejected_samples"] == s["link_messages_lost"]
    # A header per message and the changed channels' level indices: the 11-12 kbit/s of
    # the Rust Monte Carlo (README), far below the 51.2 kbit/s of raw 8 x 64-bit states.
    assert 5000 < s["link_bits_per_second"] < 20000
    assert s["link"] == {"loss": 0.1, "burst_length": 0.0, "latency_s": 0.0, "bandwidth_bps": 0.0, "seed": 3,
                         "compensate_latency": True, "ideal": False}


def test_no_link_by_default():
    s = summarize(run_dock(DockRunConfig(fmu=fmu_path("etqmpc"), case=1, fidelity="matched", duration=1.0)))
    assert s["link"]["ideal"] and s["link_messages_lost"] == 0 and s["link_bits_per_second"] == 0.0


@pytest.mark.parametrize("args, message", [
    (["--loss", "1.5"], "--loss: needs a number in [0, 1]"),
    (["--latency", "-1"], "--latency: needs a number in [0, 10] s"),
    (["--bandwidth", "nan"], "--bandwidth: needs a number in [0, 1e+09] bit/s"),
    (["--burst", "0.5"], "link burst length must be 0 (independent loss) or in [1, 1e6]"),
    (["--loss", "0.99", "--burst", "10"], "link loss must be at most burst / (1 + burst)"),
])
def test_bad_link_options_name_the_option(tmp_path, capsys, args, message):
    code = None
    try:
        code = main(["dock", "--fmu", str(fmu_path("etqmpc")), "--out", str(tmp_path), "--quiet", *args])
    except SystemExit as e:  # argparse's own range errors
        code = e.code
    assert code == 2
    assert message in capsys.readouterr().err


def test_link_options_reach_summary_json(tmp_path):
    assert main(["dock", "--fmu", str(fmu_path("etqmpc")), "--fidelity", "matched", "--duration", "2",
                 "--loss", "0.3", "--burst", "5", "--bandwidth", "14000", "--link-seed", "9",
                 "--out", str(tmp_path), "--quiet", "--no-render"]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["link"]["burst_length"] == 5.0 and s["link"]["bandwidth_bps"] == 14000.0
    assert s["link_messages_lost"] > 0 and 0 < s["link_bits_per_second"] <= 14000.0


def test_latency_reaches_the_fmu():
    # 0.2 s latency and no loss: nothing arrives for the first 20 ticks (each a lost
    # sample for the controller), then one message every tick. A master that dropped
    # `link.latency` would report 0.
    s = summarize(run_dock(DockRunConfig(fmu=fmu_path("etqmpc"), case=1, fidelity="matched", duration=1.0,
                                         link=LinkConfig(latency=0.2))))
    assert (s["rejected_samples"], s["link_messages_lost"]) == (20, 0)


# Each rule of LinkConfig.validate at and just past its boundary. The master checks the
# link before it starts the FMU (an error before any physics), and the FMU checks it
# again at fmi2ExitInitializationMode; the two copies of the rules must agree, or a
# configuration would pass one and fail the other.
FMU_LINK_NAMES = dict(LINK_REALS, seed="link.seed")
LINK_EDGES = [
    {}, {"loss": 1.0}, {"loss": 1.0 + 1e-9}, {"loss": -1e-9}, {"loss": math.nan},
    {"burst_length": 1.0}, {"burst_length": 0.999}, {"burst_length": 1e6}, {"burst_length": 1e6 * 1.001},
    {"burst_length": 9.0, "loss": 0.9}, {"burst_length": 9.0, "loss": 0.9 + 1e-6},
    {"latency": 10.0}, {"latency": 10.001}, {"latency": -1e-9}, {"latency": math.inf},
    {"bandwidth": 1.0}, {"bandwidth": 0.999}, {"bandwidth": 1e9}, {"bandwidth": 1.001e9},
    {"seed": 0}, {"seed": 2**31 - 1}, {"seed": -1},
]


@pytest.mark.parametrize("edge", LINK_EDGES, ids=lambda e: ",".join(f"{k}={v}" for k, v in e.items()) or "ideal")
def test_link_rules_match_the_fmu(edge):
    link = LinkConfig(**edge)
    try:
        link.validate()
        python_ok = True
    except ValueError:
        python_ok = False
    ctrl = ControllerFmu(fmu_path("etqmpc"))
    try:
        ctrl.set_link(link)
        hov = HovMotion()
        ctrl.initialize(np.zeros(8), dock_inputs(hov, 0.0))
        fmu_ok = True
    except FmuError as e:
        fmu_ok = False
        # The FMU's error names a parameter this configuration sets (the one it broke),
        # not an internal field (before the burst fix: `p_good_to_bad`).
        names = [f"`{FMU_LINK_NAMES[k]}`" for k in edge]
        assert any(name in str(e) for name in names), (names, str(e))
    finally:
        ctrl.close()
    assert python_ok == fmu_ok, f"{edge}: master {'accepts' if python_ok else 'rejects'}, FMU " \
                                f"{'accepts' if fmu_ok else 'rejects'}"
