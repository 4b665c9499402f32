"""One exception root for usm-qp, with one category per kind of thing that can be wrong.

Every error a user can cause (a bad file, a bad name, a bad number, a bad array) derives
from :class:`UsmQpError`, so the CLI turns it into one line and exit status 2, and a
Python caller can catch one class. The categories say *what* was wrong:

==================  ==================================================================
category            raised for
==================  ==================================================================
ModelError          a robot or scene description (MJCF) that is missing, malformed or
                    breaks the USM conventions of docs/robot.md
FrameNotFound       a frame (site) name the robot does not have (a ModelError)
StateError          a configuration q, a velocity zeta, a matrix T(q) or a wrench of the
                    wrong shape or with NaN/inf
TaskError           a task's parameters or rows (gains, targets, Jacobian shapes)
ParameterError      a component's parameter (type, range, unknown mode); subclasses
                    name the component: ResolutionError, AllocationError,
                    GuidanceError, ControlError, SimulationError
SolverNotFound      a QP back-end name that is unknown or not installed
QPSolveError        a QP back-end that failed or returned no (valid) solution
ConfigError         a scenario file or a command-line override
ResultsError        a results folder that is missing, unreadable or from another version
DivergenceError     a simulation whose state became non-finite
ClusterError        a Dask cluster that cannot be reached, has no worker, or whose
                    workers have other package versions than the client
==================  ==================================================================

The parameter categories also derive from ValueError (and FrameNotFound from KeyError),
so code written against the built-in exceptions keeps working.
"""

from __future__ import annotations


class UsmQpError(Exception):
    """Root of every error raised by usm-qp on bad input or an impossible request."""


class ModelError(UsmQpError, ValueError):
    """A robot or scene description is missing, malformed, or lacks what usm-qp needs."""


class FrameNotFound(ModelError, KeyError):
    """A frame (MJCF site) name that the robot does not have; lists the valid names."""

    def __init__(self, name, valid: list[str]):
        self.name = name
        self.valid = list(valid)
        super().__init__(f"unknown frame {name!r}; valid frames: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError would quote the whole message
        return self.args[0]


class StateError(UsmQpError, ValueError):
    """A configuration, velocity, matrix or wrench of the wrong shape, or not finite."""


class TaskError(UsmQpError, ValueError):
    """A task was given inconsistent shapes, non-finite numbers or a bad gain."""


class ParameterError(UsmQpError, ValueError):
    """A component parameter of the wrong type, out of range, or an unknown mode."""


class ResolutionError(ParameterError):
    """A resolution's parameter (damping, tolerances, fallback chain, time budget)."""


class AllocationError(ParameterError):
    """A thrust allocator's parameter (method, limits, weights, thruster index)."""


class GuidanceError(ParameterError):
    """A guidance law's parameter or path (look-ahead, waypoints, switch distance)."""


class ControlError(ParameterError):
    """A controller's parameter (gains, goal, target, limits)."""


class SimulationError(ParameterError):
    """A simulator's parameter (rates, lags, currents, faults, callbacks)."""


class SolverNotFound(UsmQpError, ValueError):
    """A QP back-end name that is unknown or not installed."""


class QPSolveError(UsmQpError, RuntimeError):
    """A QP back-end returned no solution (infeasible, unbounded, failed, or an answer
    that is not finite or violates its own constraints).

    ``reason``: ``"no solution"`` (an answer without a valid solution) or ``"error"``
    (the back-end raised).
    """

    def __init__(self, message: str, reason: str = "no solution"):
        super().__init__(message)
        self.reason = reason


class ConfigError(UsmQpError, ValueError):
    """A scenario file or CLI override that does not validate."""


class ResultsError(UsmQpError):
    """A results folder (for replay or rerun) that is missing, corrupt or incompatible."""


class DivergenceError(UsmQpError):
    """The simulated state became non-finite (or MuJoCo rejected its acceleration)."""


class ClusterError(UsmQpError):
    """A Dask cluster that cannot be reached, has no worker, or runs other versions."""
