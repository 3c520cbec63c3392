"""The exceptions of :mod:`bsmc`.

Every error that bsmc raises for its own reasons is a :class:`BsmcError`;
bad configuration (an unknown scenario, preset or override key, a value out
of range) is a :class:`ConfigError`, which is also a :class:`ValueError` and
names the offending key. Arguments of the wrong Python type raise
:class:`TypeError`, wrongly shaped arrays :class:`ValueError`.
"""

from __future__ import annotations

from typing import Optional, Tuple

__all__ = ["BsmcError", "ConfigError"]


class BsmcError(Exception):
    """Base class of the errors raised by bsmc (also for internal errors: a
    Rust panic surfaces as a ``BsmcError``, never as ``PanicException``)."""


class ConfigError(BsmcError, ValueError):
    """Bad configuration: an unknown scenario, preset or override key, or a
    value that fails validation.

    Attributes:
        key: the dotted key at fault (for example ``"gains.c1"``,
            ``"preset"``, ``"scenario"``, ``"t_end"``), or ``None`` when the
            error is in a scenario file as a whole (the message then names
            the file, the line and the key).
    """

    key: Optional[str]

    def __init__(self, message: str, key: Optional[str] = None) -> None:
        super().__init__(message)
        self.key = key

    def __reduce__(self) -> Tuple[type, Tuple[str, Optional[str]]]:
        # keep `key` when pickled (for example on the way back from a worker)
        return (type(self), (str(self.args[0]) if self.args else "", self.key))
