"""The library's errors about a named argument. ``str()`` names the argument as the
library calls it (``entry must be last, best or an index ...``); the command line
shows it as its flag instead (``--entry must be ...``: ``--`` and the name with
``-`` for ``_``), so library messages never name CLI flags."""

from __future__ import annotations


class ArgumentError(ValueError):
    """A bad value of the argument ``arg``; ``message`` follows its name."""

    def __init__(self, arg: str, message: str) -> None:
        super().__init__(f"{arg} {message}")
        self.arg, self.message = arg, message

    def as_flag(self) -> str:
        """The message with the argument as a command-line flag."""
        return f"--{self.arg.replace('_', '-')} {self.message}"
