"""Errors that fluidsurf raises for bad input, before any expensive work."""


class InputError(ValueError):
    """A parameter, scene key or command-line value is out of its allowed range."""


class SurfaceError(ValueError):
    """A surface (file or generated) cannot be used: it names the file and the problem."""
