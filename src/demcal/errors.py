"""Exceptions shared by all of demcal.

A user mistake (bad file, bad value, impossible request) raises :class:`InputError`
with a message that fits on one line and names the problem; the CLI prints it as
``error: <message>`` and exits with code 2. Anything else is a bug and keeps its
traceback.
"""


class DemcalError(Exception):
    """Base class of every error demcal raises on purpose."""


class InputError(DemcalError, ValueError):
    """Bad input from the user: a file, a config value, a data table, an option."""


class SimulationError(DemcalError, RuntimeError):
    """A simulation that cannot go on (NaN, runaway particle); the message names the likely cause."""
