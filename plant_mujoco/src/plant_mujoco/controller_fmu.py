"""The controller FMU (``etqmpc.fmu``, SPEC §10) through fmpy, by variable name.

``ControllerFmu`` is a thin co-simulation slave wrapper: it checks that the FMU has the
SPEC §10 variables, collects the FMU's log messages, and turns every FMI status worse
than ``fmi2Warning`` into an ``FmuError`` that names the call, the status, the time and
the FMU's last logged reason. ``fmi2Discard`` from ``fmi2DoStep`` is handled as FMPy's
``simulateCS`` does: the master asks ``fmi2Terminated`` / ``fmi2LastSuccessfulTime`` and
stops (a fixed-step controller cannot retry a shorter step).
"""

from __future__ import annotations

import shutil
import zipfile
from ctypes import byref
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Discard,
    fmi2LastSuccessfulTime,
    fmi2Terminated,
)

STATE_NAMES = ("x", "y", "z", "psi", "u", "v", "w", "r")
UUV_INPUTS = tuple(f"uuv.{n}" for n in STATE_NAMES)
HOV_INPUTS = ("hov.x", "hov.y", "hov.z", "hov.psi", "hov.u", "hov.v")
THRUST_OUTPUTS = tuple(f"thrust[{i}]" for i in range(1, 7))
REF_OUTPUTS = tuple(f"ref.{n}" for n in STATE_NAMES)
COUNTERS = ("solves", "transmissions", "solverFailures", "rejectedSamples", "link.messagesLost", "link.bitsSent",
            "guard.frozenSamples", "guard.gatedSamples")
#: The acoustic link's FMU parameters (issue #7; all zero: no link), by LinkConfig field.
LINK_REALS = {"loss": "link.loss", "burst_length": "link.burstLength", "latency": "link.latency",
              "bandwidth": "link.bandwidth"}
FLAGS = ("triggered", "localMode")
CONTROLLERS = {"etqmpc": 0, "mpc": 1, "bsc": 2}
REQUIRED = (UUV_INPUTS + HOV_INPUTS + THRUST_OUTPUTS + REF_OUTPUTS + COUNTERS + FLAGS + ("controller", "thrustMax")
            + tuple(LINK_REALS.values()) + ("link.seed", "link.compensateLatency"))
STATUS_NAMES = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")


class FmuError(RuntimeError):
    """The FMU could not be loaded or an FMI call returned Discard, Error or Fatal."""


@dataclass(frozen=True)
class Command:
    """The FMU's outputs after one ``fmi2DoStep(t, h)``: what to apply over [t, t + h)."""

    thrust: np.ndarray  # thrust[1..6], N
    reference: np.ndarray  # ref.x .. ref.r at t
    triggered: bool
    local_mode: bool
    solves: int


def _status_name(status: int) -> str:
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"status {status}"


def check_fmu_file(path: Path) -> None:
    """Raise FmuError unless `path` is an FMI 2.0 co-simulation FMU with the SPEC §10 variables."""
    if not Path(path).is_file():
        raise FmuError(f"no such FMU: {path} (run `make fmu`)")
    if not zipfile.is_zipfile(path):
        raise FmuError(f"{path} is not an FMU (not a zip archive)")
    try:
        md = read_model_description(str(path))
    except Exception as e:  # noqa: BLE001 - fmpy raises plain Exception for bad XML
        raise FmuError(f"{path}: unreadable modelDescription.xml: {e}") from e
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise FmuError(f"{path}: needs an FMI 2.0 co-simulation FMU, got FMI {md.fmiVersion}")
    names = {v.name for v in md.modelVariables}
    missing = [n for n in REQUIRED if n not in names]
    if missing:
        raise FmuError(f"{path}: not a docking controller FMU (SPEC §10), missing {', '.join(missing)}")


class ControllerFmu:
    """One instance of the controller FMU. Use as a context manager (frees the instance)."""

    def __init__(self, path: Path, instance_name: str = "controller"):
        check_fmu_file(path)
        self.path = Path(path)
        self.log: list[tuple[int, str]] = []  # (status, message) from the FMU's logger
        md = read_model_description(str(path))
        self._vr = {v.name: v.valueReference for v in md.modelVariables}
        self._dir = extract(str(path))
        self._callbacks = self._make_callbacks()
        self._slave = FMU2Slave(guid=md.guid, unzipDirectory=self._dir,
                                modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)
        self._instantiated = False
        self._call("fmi2Instantiate", -1.0, self._slave.instantiate, callbacks=self._callbacks, loggingOn=True)
        self._instantiated = True
        self._uuv_vr = self.refs(UUV_INPUTS)
        self._hov_vr = self.refs(HOV_INPUTS)
        self._inputs_vr = self._uuv_vr + self._hov_vr
        self._thrust_vr = self.refs(THRUST_OUTPUTS)
        self._ref_vr = self.refs(REF_OUTPUTS)
        self._flags_vr = self.refs(FLAGS)
        self._solves_vr = self.refs(("solves",))

    # ---- set-up ---------------------------------------------------------------

    def _make_callbacks(self) -> fmi2CallbackFunctions:
        def logger(_env, _instance, status, _category, message):
            self.log.append((int(status), message.decode("utf-8", "replace") if message else ""))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:  # formats the FMU's printf-style messages (as fmpy's simulate_fmu does)
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(byref(callbacks))
        except Exception:  # noqa: BLE001 - without the proxy the raw format string is logged
            pass
        return callbacks

    def refs(self, names) -> list[int]:
        return [self._vr[n] for n in names]

    def last_reason(self) -> str:
        """The FMU's last logged message with a status worse than OK, if any."""
        for status, message in reversed(self.log):
            if status > 0:
                return message
        return "no reason logged"

    def warnings(self) -> list[str]:
        return [m for s, m in self.log if s == 1]

    def _call(self, what: str, t: float, fn, *args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except FMICallException as e:
            when = f" at t = {t:.4f} s" if t >= 0 else ""
            raise FmuError(f"{self.path.name}: {what} returned {_status_name(e.status)}{when}: "
                           f"{self.last_reason()}") from e
        except Exception as e:  # noqa: BLE001 - fmpy raises plain Exception on instantiate
            raise FmuError(f"{self.path.name}: {what} failed: {e}") from e

    def set_controller(self, name: str) -> None:
        """The `controller` parameter (etqmpc, mpc or bsc); before ``initialize``."""
        if name not in CONTROLLERS:
            raise FmuError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")
        self._call("fmi2SetInteger(controller)", -1.0, self._slave.setInteger,
                   self.refs(("controller",)), [CONTROLLERS[name]])

    def set_link(self, link) -> None:
        """The `link.*` parameters from a master.LinkConfig; before ``initialize``. The FMU
        checks them again at fmi2ExitInitializationMode (its error names the parameter)."""
        s = self._slave
        reals = list(LINK_REALS.items())
        self._call("fmi2SetReal(link.*)", -1.0, s.setReal, self.refs([n for _, n in reals]),
                   [float(getattr(link, f)) for f, _ in reals])
        self._call("fmi2SetInteger(link.seed)", -1.0, s.setInteger, self.refs(("link.seed",)), [int(link.seed)])
        self._call("fmi2SetBoolean(link.compensateLatency)", -1.0, s.setBoolean,
                   self.refs(("link.compensateLatency",)), [bool(link.compensate_latency)])

    def initialize(self, state: np.ndarray, dock: np.ndarray, start_time: float = 0.0) -> None:
        """Set up the experiment; the reference is planned from `state` and `dock` (SPEC §10)."""
        s = self._slave
        self._call("fmi2SetupExperiment", start_time, s.setupExperiment, startTime=start_time)
        self._call("fmi2EnterInitializationMode", start_time, s.enterInitializationMode)
        self._set_inputs(state, dock, start_time)
        self._call("fmi2ExitInitializationMode", start_time, s.exitInitializationMode)

    # ---- stepping -------------------------------------------------------------

    def _set_inputs(self, state: np.ndarray, dock: np.ndarray, t: float) -> None:
        values = [float(v) for v in state] + [float(v) for v in dock]
        self._call("fmi2SetReal(inputs)", t, self._slave.setReal, self._inputs_vr, values)

    def step(self, t: float, h: float, state: np.ndarray, dock: np.ndarray) -> Command:
        """Gauss-Seidel step: inputs = plant state and dock at t, ``fmi2DoStep(t, h)``, outputs."""
        self._set_inputs(state, dock, t)
        try:
            self._slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        except FMICallException as e:
            raise FmuError(self._do_step_failure(e.status, t)) from e
        s = self._slave
        thrust = np.array(self._call("fmi2GetReal(thrust)", t, s.getReal, self._thrust_vr))
        reference = np.array(self._call("fmi2GetReal(ref)", t, s.getReal, self._ref_vr))
        triggered, local_mode = self._call("fmi2GetBoolean", t, s.getBoolean, self._flags_vr)
        (solves,) = self._call("fmi2GetInteger(solves)", t, s.getInteger, self._solves_vr)
        return Command(thrust, reference, bool(triggered), bool(local_mode), int(solves))

    def _do_step_failure(self, status: int, t: float) -> str:
        reason = self.last_reason()
        if status != fmi2Discard:
            return f"{self.path.name}: fmi2DoStep returned {_status_name(status)} at t = {t:.4f} s: {reason}"
        # As FMPy's simulateCS: a Discard may mean the FMU wants the simulation to end.
        try:
            terminated = self._slave.getBooleanStatus(fmi2Terminated)
            last = self._slave.getRealStatus(fmi2LastSuccessfulTime)
            detail = f"fmi2Terminated = {terminated}, last successful time {last:.4f} s"
        except FMICallException:
            detail = "the FMU reports no fmi2Terminated / fmi2LastSuccessfulTime status"
        return (f"{self.path.name}: fmi2DoStep returned fmi2Discard at t = {t:.4f} s ({detail}): {reason}; "
                "a fixed-step master cannot retry a shorter step, so the run stops")

    def counters(self) -> dict[str, int]:
        values = self._call("fmi2GetInteger(counters)", -1.0, self._slave.getInteger, self.refs(COUNTERS))
        return dict(zip(COUNTERS, (int(v) for v in values)))

    def thrust_max(self) -> float:
        return float(self._call("fmi2GetReal(thrustMax)", -1.0, self._slave.getReal, self.refs(("thrustMax",)))[0])

    # ---- tear-down ------------------------------------------------------------

    def close(self) -> None:
        if self._instantiated:
            self._instantiated = False
            try:
                self._slave.terminate()
            except FMICallException:
                pass  # terminate after an Error is allowed to fail; free the instance anyway
            self._slave.freeInstance()
        shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self) -> ControllerFmu:
        return self

    def __exit__(self, *_exc) -> None:
        self.close()
