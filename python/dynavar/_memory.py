"""The memory limit of the compiled core.

Every allocation whose size follows from the arguments (a dynamic surface of epochs x taus, a
schedule's windows, the block sums of the dynamic engine) is sized before it is made and
refused with :class:`dynavar.TooLargeError` when it exceeds this limit, instead of exhausting
the machine. The default is the machine's physical memory, read once at import.
"""

from __future__ import annotations

import os

from . import _core
from ._input import as_count


def _physical_memory() -> int | None:
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # not a POSIX system
        return None


def set_memory_limit(nbytes=None) -> int:
    """Set the largest single allocation dynavar's core makes for a call, in bytes.

    Parameters
    ----------
    nbytes : int, optional
        The limit in bytes (>= 1). ``None`` restores the default: the machine's physical memory
        (no limit where the operating system does not report it).

    Returns
    -------
    int
        The limit now in force.
    """
    if nbytes is None:
        phys = _physical_memory()
        nbytes = phys if phys is not None else 2**64 - 1
    nbytes = min(as_count("nbytes", nbytes, 1, what="bytes"), 2**64 - 1)
    _core.set_memory_limit(nbytes)
    return nbytes


def memory_limit() -> int:
    """The limit of :func:`set_memory_limit` in force, in bytes."""
    return int(_core.memory_limit())


set_memory_limit()
