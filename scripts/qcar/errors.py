"""The errors a user can act on. The command line prints them as one line and exits with
status 2; anything else is a bug and keeps its traceback."""

from __future__ import annotations


class QcarError(Exception):
    """Bad input or an unusable environment: the message says what was wrong and what is allowed."""


class ParameterError(QcarError, ValueError):
    """A parameter name, type or value the model description does not allow."""


class FMUError(QcarError):
    """An FMI call failed; carries the FMU's own log lines for that call."""

    def __init__(self, call_error: Exception | str, log: list[str] | None = None):
        self.call_error = str(call_error)
        self.log = list(log or [])
        reason = "; ".join(self.log) if self.log else "the FMU logged no reason"
        super().__init__(f"{reason} ({self.call_error})")


class WorkerError(QcarError):
    """A Dask worker cannot run the cases (a missing package, another Python)."""
