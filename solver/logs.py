"""What fluidsurf's logging prints: FFCx's and UFL's messages below WARNING kept quiet,
and Python warnings as their own text.

`quiet_logging()` is called first by the command line and by every demo and test that
compiles forms.
"""

from __future__ import annotations

import logging
import sys


def quiet_logging() -> None:
    # FFCx logs every JIT compile at INFO through the root logger, and a later
    # logging.basicConfig(level=INFO) in the JIT path would win if the root logger had
    # no handler yet: configure it first.
    # setuptools' distutils shim also lowers the root logger's level when the JIT
    # builds an extension, so the handler itself filters below WARNING.
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(levelname)s: %(message)s")
    logging.getLogger().setLevel(logging.WARNING)
    for handler in logging.getLogger().handlers:
        handler.setLevel(logging.WARNING)
    for name in ("ffcx", "UFL", "FFCX", "ufl"):
        logging.getLogger(name).setLevel(logging.WARNING)
    # FFCx turns on logging.captureWarnings, which would print each of fluidsurf's
    # warnings as "py.warnings: WARNING: fluidsurf: warning: ...": print the warning's
    # own text (as format_warning does) instead.
    captured = logging.getLogger("py.warnings")
    captured.propagate = False
    if not captured.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(_WarningText())
        captured.addHandler(handler)


class _WarningText(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return record.getMessage().rstrip("\n")


def format_warning(message, category, filename, lineno, line=None) -> str:
    """`warnings.formatwarning` of the command line: "fluidsurf: warning: TEXT"."""
    return f"fluidsurf: warning: {message}\n"
