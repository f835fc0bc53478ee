"""The one place where user arguments become what the core takes.

Value checks (rate > 0, no inf, enough samples, known keywords) live in the core, which
raises typed errors naming the argument; this module only turns Python objects into a
contiguous float64 vector and a tau specification, and rejects what cannot be converted.
"""

from __future__ import annotations

import numbers

import numpy as np

from .errors import InvalidArgumentError

DATA_TYPES = {"freq": "freq", "rate": "freq", "frequency": "freq", "phase": "phase", "angle": "phase"}
TAU_KEYWORDS = ("octave", "decade", "all")


def as_data(data, name: str = "data") -> np.ndarray:
    """Return `data` as a contiguous 1-D float64 array, or raise naming what is wrong."""
    if isinstance(data, (str, bytes)):
        raise InvalidArgumentError(f"{name} must be a 1-D array of numbers, got a {type(data).__name__}")
    try:
        arr = np.asarray(data)
    except Exception as exc:  # ragged lists and the like
        raise InvalidArgumentError(f"{name} cannot be read as an array of numbers: {exc}") from None
    if arr.dtype == object or arr.dtype.kind in "USV":
        try:
            arr = arr.astype(np.float64)
        except (TypeError, ValueError):
            raise InvalidArgumentError(
                f"{name} must hold numbers only (dtype {arr.dtype} could not be converted to float)"
            ) from None
    if arr.dtype.kind == "c":
        raise InvalidArgumentError(f"{name} must be real, got complex values")
    if arr.dtype.kind == "b":
        raise InvalidArgumentError(f"{name} must hold numbers, got booleans")
    if arr.ndim != 1:
        raise InvalidArgumentError(
            f"{name} must be 1-D, got an array of shape {arr.shape}"
            + ("; pass one column (axis) at a time" if arr.ndim == 2 else "")
        )
    return np.ascontiguousarray(arr, dtype=np.float64)


def as_data_type(data_type) -> str:
    """Canonical data type name: 'freq' (rate) or 'phase' (angle)."""
    if not isinstance(data_type, str) or data_type not in DATA_TYPES:
        raise InvalidArgumentError(
            f"data_type={data_type!r} is not one of 'freq', 'rate', 'phase', 'angle'"
        )
    return DATA_TYPES[data_type]


def as_rate(rate) -> float:
    """The sampling rate as a float (its value is checked by the core)."""
    if isinstance(rate, bool) or not isinstance(rate, (numbers.Real, np.floating, np.integer)):
        raise InvalidArgumentError(f"rate={rate!r} must be a number (samples per second)")
    return float(rate)


def as_taus(taus):
    """(keyword, seconds) for the core: exactly one of the two is not None."""
    if taus is None:
        return "octave", None
    if isinstance(taus, str):
        if taus not in TAU_KEYWORDS:
            raise InvalidArgumentError(
                f"taus={taus!r} is not one of 'octave', 'decade', 'all' (or give averaging times in seconds)"
            )
        return taus, None
    try:
        arr = np.atleast_1d(np.asarray(taus, dtype=np.float64))
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"taus={taus!r} must be a keyword or averaging times in seconds") from None
    if arr.ndim != 1:
        raise InvalidArgumentError(f"taus must be 1-D, got shape {arr.shape}")
    return None, [float(t) for t in arr]
