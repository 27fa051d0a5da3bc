"""Errors that fluidsurf raises: bad input (before any expensive work), failed solves."""


class InputError(ValueError):
    """A parameter, scene key or command-line value is out of its allowed range."""


class SurfaceError(ValueError):
    """A surface (file or generated) cannot be used: it names the file and the problem."""


class SolverFailure(RuntimeError):
    """The linear solve did not converge or gave a non-finite solution."""


class SimulationFailure(RuntimeError):
    """A step failed: the message names the step, the time and the cause."""


class RunInterrupted(Exception):
    """A run stopped by SIGINT or SIGTERM, its output consistent at the step it reached.

    exit_code: 128 + the signal's number (130 for SIGINT, 143 for SIGTERM), the shell's
    convention for a process ended by a signal.
    """

    def __init__(self, signal_number: int, message: str, reported: bool = False):
        super().__init__(message)
        self.signal_number = signal_number
        self.exit_code = 128 + signal_number
        self.reported = reported  # the run has printed its message already
