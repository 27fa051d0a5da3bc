"""Errors that fluidsurf raises: bad input (before any expensive work), failed solves."""


class InputError(ValueError):
    """A parameter, scene key or command-line value is out of its allowed range."""


class SurfaceError(ValueError):
    """A surface (file or generated) cannot be used: it names the file and the problem."""


class SolverFailure(RuntimeError):
    """The linear solve did not converge or gave a non-finite solution."""
