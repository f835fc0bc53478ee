"""Time-interval-error statistics and the parabolic deviation: :func:`mtie`, :func:`tierms`,
:func:`pdev` (allantools' names and definitions; the core's ``timing`` module, O(N) per tau).

MTIE and TIE rms are in the unit of the phase (angle) points, for rate data the rate unit times
seconds; PDEV is in the rate unit. Rate data are integrated as they are: a frequency offset (a
gyro's bias) is part of the time error that MTIE and TIE rms see. allantools removes the mean
frequency before integrating; pass ``data - data.mean()`` for its numbers. They have no published EDF here: :func:`dynavar.confidence`
and :func:`dynavar.fit_noise` refuse them with a message, and ``errs`` is ``dev / sqrt(n)`` as in
allantools.
"""

from __future__ import annotations

import numpy as np

from . import _core
from ._input import as_data, as_data_type, as_rate, as_taus
from .errors import InvalidArgumentError, TooShortError
from .static import StaticResult

_LONG = {"mtie": "maximum time interval error", "tierms": "time interval error (rms)", "pdev": "parabolic deviation"}


def _timing(name, data, rate, data_type, taus) -> StaticResult:
    arr, dt, r = as_data(data), as_data_type(data_type), as_rate(rate)
    kind, seconds = as_taus(taus)
    points = arr.size + (1 if dt == "freq" else 0)
    top = (points - 1) // 2 if name == "pdev" else points - 1
    if top < 1:
        need = (3 if name == "pdev" else 2) - (1 if dt == "freq" else 0)
        raise TooShortError(f"{name}: {arr.size} samples given, at least {need} needed")
    ms = [int(m) for m in _core.tau_factors(r, top, kind, seconds)]
    if not ms:
        raise InvalidArgumentError(f"taus={taus!r}: no averaging time fits {name} on {arr.size} samples at {r:g} Hz")
    devs, ns = _core.timing_dev(name, arr, r, dt, ms)
    ns = ns.astype(np.int64)
    keep = ns >= (2 if name == "pdev" else 1)
    m = np.asarray(ms, dtype=np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        errs = devs / np.sqrt(ns)
    return StaticResult(taus=m[keep] / r, devs=devs[keep], errs=errs[keep], ns=ns[keep], m=m[keep], estimator=name, rate=r,
                        data_type=dt, n_samples=arr.size, dropped=m[~keep] / r, _data=arr)


def _make(name: str):
    def fn(data, rate=1.0, data_type="freq", taus="octave"):
        return _timing(name, data, rate, data_type, taus)

    fn.__name__ = fn.__qualname__ = name
    fn.__doc__ = f"""{_LONG[name].capitalize()} of `data` (see :mod:`dynavar.timing` for the definition).

    Parameters
    ----------
    data : array_like, shape (M,)
        Samples; NaN marks a missing sample (windows and terms touching it are left out).
    rate : float, default 1.0
        Sampling rate in Hz.
    data_type : {{"freq", "rate", "phase", "angle"}}, default "freq"
    taus : {{"octave", "decade", "all"}} or array_like of float, default "octave"

    Returns
    -------
    StaticResult
        Unpacks as ``taus, devs, errs, ns`` like allantools.
    """
    return fn


mtie = _make("mtie")
tierms = _make("tierms")
pdev = _make("pdev")
