"""Scheduled actuator faults of a closed-loop run (docs/reliability.md).

A :class:`ThrusterFault` breaks one thruster at a given time: in the simulator (the
MuJoCo actuator gives no force, or stays at its thrust of that moment) and, the fault
being assumed detected at once, in the controller's thrust allocator (if it has one),
which removes it from T(q) and compensates a stuck thruster's known wrench.

:class:`FaultParams` is the scenario table ``[faults]``: thrusters numbered 1..m as in
the robot description, one failure time and one mode for all of them.
"""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import field_validator

from usm_qp.checks import as_choice, as_float, as_int
from usm_qp.control.allocation import FAILURE_MODES, FailureMode
from usm_qp.errors import SimulationError
from usm_qp.params import F, Params


@dataclass(frozen=True)
class ThrusterFault:
    """Thruster ``thruster`` (0-based) fails at ``time`` [s] in ``mode`` zero or stuck."""

    thruster: int
    time: float
    mode: FailureMode = "zero"

    def __post_init__(self) -> None:
        as_int(self.thruster, "ThrusterFault: thruster (0-based)", ge=0, error=SimulationError)
        as_float(self.time, "ThrusterFault: time [s]", ge=0.0, error=SimulationError)
        as_choice(self.mode, "ThrusterFault: mode", FAILURE_MODES, error=SimulationError)


class FaultParams(Params):
    """Thruster failures: the listed thrusters fail at ``time_s`` (docs/reliability.md).

    The simulator applies them physically (MuJoCo actuator at 0, or held at its thrust of
    that moment) and the allocator, told at once, removes them from T(q).
    """

    error = SimulationError

    thrusters: tuple[int, ...] = F((), "failed thrusters, numbered 1..m as in the robot [-]")
    time_s: float = F(0.0, "when they fail [s]", ge=0.0)
    mode: FailureMode = F("zero", "zero (no force) or stuck (frozen at its thrust at time_s)")

    @field_validator("thrusters")
    @classmethod
    def _numbered_from_one(cls, value: tuple[int, ...]) -> tuple[int, ...]:
        if any(j < 1 for j in value):
            raise ValueError(f"thrusters are numbered from 1, got {list(value)}")
        if len(set(value)) != len(value):
            raise ValueError(f"repeated thruster in {list(value)}")
        return value

    def faults(self, n_thrusters: int) -> tuple[ThrusterFault, ...]:
        """The faults (0-based thrusters) for a robot with ``n_thrusters``."""
        bad = [j for j in self.thrusters if j > n_thrusters]
        if bad:
            raise SimulationError(f"thrusters: the robot has thrusters 1..{n_thrusters}, "
                                  f"not {bad[0]}")
        return tuple(ThrusterFault(j - 1, self.time_s, self.mode) for j in self.thrusters)


class FaultSchedule:
    """The faults of a run, applied once each when their time comes."""

    def __init__(self, faults=()):
        try:
            faults = tuple(faults)
        except TypeError:
            raise SimulationError(f"FaultSchedule: faults must be a list of ThrusterFault, "
                                  f"got {faults!r}") from None
        for fault in faults:
            if not isinstance(fault, ThrusterFault):
                raise SimulationError(f"FaultSchedule: faults must hold ThrusterFault "
                                      f"entries, got {type(fault).__name__}")
        self.pending = sorted(faults, key=lambda f: f.time)
        self.applied: list[tuple[ThrusterFault, float]] = []  # (fault, held thrust [N])

    def apply_due(self, sim, controller, t: float) -> None:
        """Apply every fault due by time ``t`` [s] to ``sim`` and the controller's allocator
        (the controller protocol's ``allocator``: None when it has none)."""
        while self.pending and self.pending[0].time <= t + 1e-9:
            fault = self.pending.pop(0)
            held = sim.fail_thruster(fault.thruster, fault.mode)
            if controller.allocator is not None:
                controller.allocator.fail_thruster(fault.thruster, fault.mode, held)
            self.applied.append((fault, held))
