"""Exceptions of the twr package.

Every error a user can cause by input subclasses :class:`TwrError`; the CLI turns
those into one line on stderr and exit status 2.
"""


class TwrError(Exception):
    """Base class of errors caused by input (scenario, option, model)."""


class ConfigError(TwrError, ValueError):
    """A scenario field or option has an invalid value.

    The message always starts with the dotted name of the field, e.g.
    ``controller.R: must be positive definite, got [10.0, -1.0]``.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


class ModelError(TwrError):
    """The MJCF model is missing, unreadable or lacks a named element."""


class DesignError(TwrError, ValueError):
    """A controller could not be designed (uncontrollable, unstable closed loop)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM reached one of twr's programs: it unwinds as Ctrl-C does, so every
    partial file is removed on the way (see :func:`twr.cli.program_environment`)."""


class TwrWarning(UserWarning):
    """Something a run did not do as asked, or cannot do well: an infeasible reference,
    scenario tables a plant ignores. The run goes on; the CLI prints it as one line."""
