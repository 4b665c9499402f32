"""One exception root for usm-qp, with the specific errors users catch.

Every error a user can cause (a bad file, a bad name, a bad number) derives from
:class:`UsmQpError`, so the CLI can turn it into one line and exit status 2.
"""

from __future__ import annotations


class UsmQpError(Exception):
    """Root of every error raised by usm-qp on bad input or an impossible request."""


class ModelError(UsmQpError):
    """A robot or scene description is missing, malformed, or lacks what usm-qp needs."""


class FrameNotFound(UsmQpError, KeyError):
    """A frame (MJCF site) name that the robot does not have; lists the valid names."""

    def __init__(self, name: str, valid: list[str]):
        self.name = name
        self.valid = list(valid)
        super().__init__(f"unknown frame {name!r}; valid frames: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError would quote the whole message
        return self.args[0]


class TaskError(UsmQpError, ValueError):
    """A task was given inconsistent shapes, non-finite numbers or a bad gain."""


class SolverNotFound(UsmQpError, ValueError):
    """A QP back-end name that is unknown or not installed."""


class ConfigError(UsmQpError, ValueError):
    """A scenario file or CLI override that does not validate."""
