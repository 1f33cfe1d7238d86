"""Exceptions that user-facing code raises for expected failures.

Every one is a :class:`UserError`, which the command line turns into a one-line message with
exit status 2.  This module imports nothing of the package (the configuration raises
:class:`ConfigError` from here).
"""

__all__ = ["UserError", "ConfigError", "InputError", "SimulationError", "StabilityWarning"]


class UserError(Exception):
    """Base of the errors that are reported as one line, without a traceback."""


class ConfigError(UserError, ValueError):
    """A configuration value or key is invalid; the message names it and what is accepted."""


class InputError(UserError, ValueError):
    """A file or option given by the user is wrong; the message names what and where."""


class SimulationError(UserError, RuntimeError):
    """A run stopped on a stability guard; the last good state is kept.

    Attributes
    ----------
    step : int
        The step at which the guard fired.
    kind : str
        ``"nan"`` (a non-finite force), ``"inverted"`` (a cell's area ≤ 0), ``"jump"`` (a vertex
        moving further than ``max_move · l_T1``), ``"crossing"`` (a junction whose ends would
        cross in the coming move) or ``"myosin"`` (myosin diverging); docs/STABILITY.md.
    element : int
        The offending element's index (a cell, vertex or junction, as the message says).
    suggested_dt : float or None
        A time step that would work.
    """

    def __init__(self, message, *, step=None, kind=None, element=None, suggested_dt=None):
        super().__init__(message)
        self.step = step
        self.kind = kind
        self.element = element
        self.suggested_dt = suggested_dt


class StabilityWarning(UserWarning):
    """The time step was above a local stability limit during a run, though no guard fired:
    the outcome may depend on dt (docs/STABILITY.md).  Given once per simulation."""
