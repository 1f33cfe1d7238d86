"""Exceptions that user-facing code raises for expected failures.

The command line turns every :class:`UserError` (and :class:`t1taichi.config.ConfigError`)
into a one-line message with exit status 2.
"""

from t1taichi.config import ConfigError

__all__ = ["UserError", "ConfigError", "InputError", "SimulationError"]


class UserError(Exception):
    """Base of the errors that are reported as one line, without a traceback."""


class InputError(UserError, ValueError):
    """A file or option given by the user is wrong; the message names what and where."""


class SimulationError(UserError, RuntimeError):
    """A run stopped on a stability guard; the last good state is kept.

    Attributes
    ----------
    step : int
        The step at which the guard fired.
    kind : str
        ``"nan"``, ``"inverted"`` or ``"jump"``.
    element : str
        The offending element, e.g. ``"cell 12"``.
    suggested_dt : float or None
        A time step that would work.
    """

    def __init__(self, message, *, step=None, kind=None, element=None, suggested_dt=None):
        super().__init__(message)
        self.step = step
        self.kind = kind
        self.element = element
        self.suggested_dt = suggested_dt
