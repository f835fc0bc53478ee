"""The exceptions dynavar raises.

Every input error is a :class:`DynavarError`, itself a :class:`ValueError`, so
``except ValueError`` keeps working; the subclasses say what kind of problem it was.
A bug in the compiled core surfaces as :class:`InternalError` (a :class:`RuntimeError`),
never as a crash of the interpreter. A request whose result or working arrays would exceed the
memory limit (:func:`dynavar.set_memory_limit`) is a :class:`TooLargeError`, sized before anything
is allocated.
"""

from ._core import (  # noqa: F401  (re-exported)
    DynavarError,
    InternalError,
    InvalidArgumentError,
    NoFiniteDataError,
    NonFiniteError,
    TooLargeError,
    TooShortError,
)

__all__ = [
    "DynavarError",
    "InvalidArgumentError",
    "NonFiniteError",
    "TooShortError",
    "NoFiniteDataError",
    "TooLargeError",
    "InternalError",
]
