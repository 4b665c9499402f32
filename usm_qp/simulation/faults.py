"""Scheduled actuator faults of a closed-loop run (docs/reliability.md).

A :class:`ThrusterFault` breaks one thruster at a given time: in the simulator (the
MuJoCo actuator gives no force, or stays at its thrust of that moment) and, the fault
being assumed detected at once, in the controller's thrust allocator (if it has one),
which removes it from T(q) and compensates a stuck thruster's known wrench.
"""

from __future__ import annotations

from dataclasses import dataclass

from usm_qp.errors import ConfigError

FAULT_MODES = ("zero", "stuck")


@dataclass(frozen=True)
class ThrusterFault:
    """Thruster ``thruster`` (0-based) fails at ``time`` [s] in ``mode`` zero or stuck."""

    thruster: int
    time: float
    mode: str = "zero"

    def __post_init__(self) -> None:
        if self.mode not in FAULT_MODES:
            raise ConfigError(f"thruster fault mode must be one of {', '.join(FAULT_MODES)}, "
                              f"not {self.mode!r}")
        if not (self.thruster >= 0 and self.time >= 0.0):
            raise ConfigError(f"thruster fault: need thruster >= 0 and time >= 0 s, got "
                              f"{self.thruster}, {self.time}")


class FaultSchedule:
    """The faults of a run, applied once each when their time comes."""

    def __init__(self, faults=()):
        self.pending = sorted(faults, key=lambda f: f.time)
        self.applied: list[tuple[ThrusterFault, float]] = []  # (fault, held thrust [N])

    def apply_due(self, sim, controller, t: float) -> None:
        """Apply every fault due by time ``t`` [s] to ``sim`` and the controller's allocator."""
        while self.pending and self.pending[0].time <= t + 1e-9:
            fault = self.pending.pop(0)
            held = sim.fail_thruster(fault.thruster, fault.mode)
            allocator = getattr(controller, "allocator", None)
            if allocator is not None:
                allocator.fail_thruster(fault.thruster, fault.mode, held)
            self.applied.append((fault, held))
