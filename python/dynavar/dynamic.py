"""Dynamic estimators: DAVAR, DTVAR and the kurtosis-adaptive K-DTVAR.

A dynamic estimator slides a window along the record and evaluates a static estimator on each
window's samples alone. :func:`davar` uses a fixed window (Galleani and Tavella 2009);
:func:`kdtvar` lets the window length follow the kurtosis of the data inside it and, by
default, evaluates the total variance in each window (Wang, Zhu and Li 2016). The sliding-sum
engine in the core makes an epoch cost O(1) per tau (O(length) for TOTVAR), whatever the window.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np

from . import _core
from ._input import as_count, check_progress, as_data, as_data_type, as_rate, as_taus
from .classes import Confidence, check_alpha, check_level, dynamic_edf, interval, noise_classes, scale_devs, totvar_bias
from .errors import InvalidArgumentError, TooLargeError, TooShortError
from .static import ESTIMATORS


def default_windows(n: int) -> tuple:
    """The default window lengths for a record of n samples, as ``(min_window, max_window)``:
    ``max_window = n // 10`` (at least 64, at most n), so that the longest window still sees a
    tenth of the record and the surface has room for many epochs; ``min_window = max_window // 4``
    (at least 16). :func:`davar` uses ``max_window`` as its window."""
    hi = min(max(64, n // 10), n)
    return max(16, hi // 4), hi


def _record(data, need: int) -> np.ndarray:
    """The data as float64, refused first when empty (so the error names the data, not a window)."""
    arr = as_data(data)
    if arr.size == 0:
        raise TooShortError(f"data: 0 samples given, at least {need} needed")
    return arr


def _estimator(name) -> str:
    if name not in ESTIMATORS:
        raise InvalidArgumentError(f"estimator={name!r} is not one of {', '.join(map(repr, ESTIMATORS))}")
    return name


@dataclass
class ScheduleParams(Mapping):
    """The parameters a dynamic schedule was made with, as used (defaults resolved).

    Attributes
    ----------
    method : {"davar", "kdtvar"}
    hop : int
        Samples between the centres of consecutive windows.
    window : int or None
        DAVAR's window length in samples.
    min_window, max_window, initial_window : int or None
        K-DTVAR's window bounds and first window, in samples.
    window_step : float or None
        K-DTVAR's samples of window per unit of kurtosis.
    threshold : float or None
        K-DTVAR's kurtosis threshold as used; ``threshold_arg`` is what was given (a number or
        "auto").
    bias_alpha : list of int or None
        Noise classes of the TOTVAR bias correction, when it was applied.

    It also reads as a mapping of the parameters that apply (``params["hop"]``,
    ``dict(params)``), the form summary.json and the report write.
    """

    method: str
    hop: int
    window: int | None = None
    min_window: int | None = None
    max_window: int | None = None
    window_step: float | None = None
    threshold: float | None = None
    threshold_arg: object = None
    initial_window: int | None = None
    bias_alpha: list | None = None

    def _present(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}

    def __getitem__(self, key):
        present = self._present()
        if key not in present:
            raise KeyError(key)
        return present[key]

    def __iter__(self):
        return iter(self._present())

    def __len__(self):
        return len(self._present())


@dataclass(repr=False)
class DynamicResult:
    """A dynamic deviation surface over epochs and averaging times.

    Attributes
    ----------
    epochs : ndarray, shape (E,)
        Centre time of each window in seconds, ``(start + length/2) / rate``.
    start : ndarray of int64, shape (E,)
        Index of each window's first sample in the data.
    length : ndarray of int64, shape (E,)
        Window length in samples.
    taus : ndarray, shape (T,)
        Averaging times in seconds (one grid for all epochs).
    devs : ndarray, shape (E, T)
        Deviation of each window at each tau; NaN where the window is too short for that tau.
    ns : ndarray of int64, shape (E, T)
        Terms behind each value (0 where NaN).
    kurtosis : ndarray, shape (E,)
        ``m4/m2^2`` of each window's rate samples. K-DTVAR computes it to set its windows; for a
        fixed schedule (:func:`davar`) it is computed from the analysed data when first read.
    m : ndarray of int64, shape (T,)
        Averaging factors (``taus = m / rate``).
    estimator : str
        The static estimator evaluated in each window.
    rate : float
        Sampling rate in Hz.
    data_type : str
        ``"freq"`` (rate) or ``"phase"`` (angle).
    params : ScheduleParams
        The schedule's parameters as used (method, windows, hop, threshold, window_step).
    """

    epochs: np.ndarray
    start: np.ndarray
    length: np.ndarray
    taus: np.ndarray
    devs: np.ndarray
    ns: np.ndarray
    m: np.ndarray
    estimator: str
    rate: float
    data_type: str
    params: ScheduleParams = field(default_factory=lambda: ScheduleParams("custom", 1))
    bias_corrected: bool = False
    _data: np.ndarray | None = field(default=None, repr=False)
    _kurtosis: np.ndarray | None = field(default=None, repr=False)
    _alpha: np.ndarray | None = field(default=None, repr=False)

    @property
    def kurtosis(self) -> np.ndarray:
        """``m4/m2^2`` of each window's rate samples, shape (E,)."""
        if self._kurtosis is None:
            self._kurtosis = _core.window_kurtosis_of(self._data, self.data_type, self.start, self.length)
        return self._kurtosis

    def __repr__(self) -> str:
        return (
            f"DynamicResult({self.params.get('method', '?')}/{self.estimator}: {len(self.epochs)} epochs x "
            f"{len(self.taus)} taus, windows {self.length.min() if len(self.length) else 0}.."
            f"{self.length.max() if len(self.length) else 0} samples)"
        )

    def window(self, e: int) -> np.ndarray:
        """The samples of epoch `e` (a view into the analysed data)."""
        return self._data[self.start[e] : self.start[e] + self.length[e]]

    def edf(self, alpha=None) -> np.ndarray:
        """Equivalent degrees of freedom of every value, shape (E, T); see
        :func:`dynavar.classes.dynamic_edf`."""
        return dynamic_edf(self, alpha)

    @property
    def alpha(self) -> np.ndarray:
        """Noise class of the whole record at each tau, shape (T,): identified once from the
        analysed data and kept (the EDF, the intervals and the bias correction use it)."""
        if self._alpha is None:
            self._alpha = noise_classes(self._data, self.rate, self.data_type, self.m, self.estimator)
        return self._alpha

    def confidence(self, level: float = 0.683, alpha=None):
        """Chi-square bounds of every value, as a :class:`dynavar.Confidence` whose ``lo``,
        ``hi`` and ``edf`` have shape (E, T); it unpacks as ``lo, hi``."""
        level = check_level(level)
        a = self.alpha if alpha is None else check_alpha(alpha, len(self.m), self.estimator)
        e = self.edf(a)
        lo, hi = interval(self.devs, e, level)
        return Confidence(taus=self.taus, devs=self.devs, lo=lo, hi=hi, edf=e, alpha=a, level=level)

    def fit_noise(self, *, units=None, terms="QNBKR", method="wnnls", alpha=None):
        """IEEE-952 coefficients of every epoch, as (E,) arrays in a :class:`dynavar.NoiseFit`
        (:func:`dynavar.fit_noise`: all epochs at once, EDF weights per epoch and tau)."""
        from .noise import fit_noise

        return fit_noise(self, units=units, terms=terms, method=method, alpha=alpha)

    def to_frame(self):
        """Long-format :class:`pandas.DataFrame` with columns epoch, tau, dev, n (pandas needed)."""
        try:
            import pandas as pd
        except ImportError:  # pragma: no cover - optional dependency
            raise ImportError("to_frame() needs pandas: pip install pandas") from None
        E, T = self.devs.shape
        return pd.DataFrame(
            {
                "epoch": np.repeat(self.epochs, T),
                "tau": np.tile(self.taus, E),
                "dev": self.devs.ravel(),
                "n": self.ns.ravel(),
            }
        )

    def to_xarray(self):
        """:class:`xarray.Dataset` with dims ``epoch``, ``tau`` (xarray needed)."""
        try:
            import xarray as xr
        except ImportError:  # pragma: no cover - optional dependency
            raise ImportError("to_xarray() needs xarray: pip install xarray") from None
        return xr.Dataset(
            {
                "dev": (("epoch", "tau"), self.devs, {"long_name": f"{self.estimator} deviation", "units": "rate unit"}),
                "n": (("epoch", "tau"), self.ns, {"long_name": "terms"}),
                "kurtosis": ("epoch", self.kurtosis, {"long_name": "window kurtosis m4/m2^2"}),
                "start": ("epoch", self.start, {"units": "samples"}),
                "length": ("epoch", self.length, {"units": "samples"}),
            },
            coords={
                "epoch": ("epoch", self.epochs, {"units": "s", "long_name": "window centre time"}),
                "tau": ("tau", self.taus, {"units": "s", "long_name": "averaging time"}),
            },
            attrs={"estimator": self.estimator, "rate_hz": self.rate, "data_type": self.data_type, **{k: str(v) for k, v in self.params.items()}},
        )


def _taus(taus, rate: float, estimator: str, max_window: int, data_type: str) -> tuple:
    points = max_window + 1 if data_type == "freq" else max_window
    limit = int(_core.max_m(estimator, points))
    if taus is None:
        limit = min(limit, max(1, max_window // 4))
        kind, seconds = "octave", None
    else:
        kind, seconds = as_taus(taus)
    ms = _core.tau_factors(rate, limit, kind, seconds)
    if len(ms) == 0:
        raise InvalidArgumentError(f"taus={taus!r} leaves no averaging time a window of {max_window} samples can hold")
    return [int(m) for m in ms]


def _run(arr, rate, dt, estimator, start, length, kurt, taus, max_window, params, progress, bias_correction=False):
    ms = _taus(taus, rate, estimator, max_window, dt)
    progress = check_progress(progress, params.get("method", "dynamic"))
    try:
        t, devs, ns = _core.dynamic_eval(arr, rate, dt, estimator, start, length, ms, progress)
    except TooLargeError as exc:
        given = {k: params[k] for k in ("window", "min_window", "max_window", "hop") if k in params}
        args = ", ".join(f"{k}={v}" for k, v in given.items())
        raise TooLargeError(
            f"{exc} (from {args}, taus={taus!r}: {len(start)} epochs x {len(ms)} taus); "
            "raise hop, choose fewer taus, or dynavar.set_memory_limit() to allow more"
        ) from None
    E = len(start)
    devs = devs.reshape(E, len(ms))
    ns = ns.reshape(E, len(ms))  # int64 from the core
    res = DynamicResult(
        epochs=(start + length / 2.0) / rate,
        start=start,
        length=length,
        taus=t,
        devs=devs,
        ns=ns,
        _kurtosis=kurt,
        m=np.asarray(ms, dtype=np.int64),
        estimator=estimator,
        rate=rate,
        data_type=dt,
        params=params,
        _data=arr,
    )
    if bias_correction:
        if estimator != "totdev":
            raise InvalidArgumentError(f"bias_correction=True applies to estimator='totdev', not {estimator!r}")
        alpha = res.alpha  # the whole record's classes at the surface's taus
        T = length / rate
        bias = np.array([totvar_bias(alpha, t, Te) for Te in T])
        res.devs = scale_devs(res.devs, 1.0 / np.sqrt(bias))
        res.bias_corrected = True
        res.params.bias_alpha = alpha.tolist()
    return res


def davar(data, rate=1.0, data_type="freq", *, window=None, hop=None, estimator="oadev", taus=None, progress=None) -> DynamicResult:
    """Dynamic Allan variance: a static estimator on fixed windows.

    Parameters
    ----------
    data : array_like, shape (M,)
        Rate (or angle) samples; NaN marks a missing sample.
    rate : float, default 1.0
        Sampling rate in Hz.
    data_type : {"freq", "rate", "phase", "angle"}, default "freq"
    window : int, optional
        Window length in samples; default ``len(data) // 10`` (at least 64; see
        :func:`default_windows`).
    hop : int, optional
        Samples between consecutive windows; default ``max(1, window // 20)``.
    estimator : str, default "oadev"
        Any static estimator name ("adev", "oadev", "mdev", "tdev", "hdev", "ohdev", "totdev");
        "totdev" gives DTVAR.
    taus : {"octave", "decade", "all"} or array_like of float, optional
        Averaging times; default octave up to ``window/4`` samples (Stable32's rule for the
        dynamic plot).
    progress : callable or True, optional
        ``progress(done, total)``, called at most every 0.25 s while the run advances and once
        at the end with ``done == total``; ``True`` shows a tqdm bar. Ctrl-C stops the run
        (within a fraction of a second); an exception raised by `progress` stops it too.

    Returns
    -------
    DynamicResult
        ``devs[e]`` equals ``estimator(data[start[e]:start[e]+length[e]])`` at the same taus.
    """
    window = None if window is None else as_count("window", window, 4)
    arr, dt, r = _record(data, window or 4), as_data_type(data_type), as_rate(rate)
    window = default_windows(len(arr))[1] if window is None else as_count("window", window, 4, len(arr))
    hop = max(1, window // 20) if hop is None else as_count("hop", hop, 1, len(arr))
    est = _estimator(estimator)
    # the kurtosis of fixed windows is only computed when asked for (DynamicResult.kurtosis)
    start, length = _core.fixed_windows_of(len(arr), window, hop)
    params = ScheduleParams(method="davar", hop=hop, window=window)
    return _run(arr, r, dt, est, start, length, None, taus, window, params, progress)


def kdtvar(
    data,
    rate=1.0,
    data_type="freq",
    *,
    min_window=None,
    max_window=None,
    window_step=None,
    threshold="auto",
    initial_window=None,
    hop=None,
    estimator="totdev",
    taus=None,
    bias_correction=False,
    reference_span=None,
    progress=None,
) -> DynamicResult:
    """K-DTVAR: the kurtosis-adaptive dynamic total variance (Wang, Zhu and Li 2016).

    The window length follows eq. (3) of the paper,
    ``L[e+1] = clip(round(L[e] - window_step * (K[e] - threshold)), min_window, max_window)``,
    where ``K[e]`` is the kurtosis of window e: it shrinks where the signal changes (K above the
    threshold) and grows back where it is calm. Each window's data are mirror-extended (TOTVAR).

    Parameters
    ----------
    data, rate, data_type
        As for :func:`davar`.
    min_window, max_window : int, optional
        Bounds lambda1 and lambda2 of the window length, in samples; by default
        :func:`default_windows` (``max_window = len(data) // 10``, ``min_window = max_window // 4``);
        one given alone keeps the other's default within its bound.
    window_step : float, optional
        Samples of length change per unit of kurtosis excess; default
        ``2 hop (max_window - min_window) / min_window`` (moves across the range within
        ``min_window/2`` samples when ``K - k = 1``).
    threshold : float or "auto", default "auto"
        k. ``"auto"``: mean + 2 sd of the kurtosis of non-overlapping ``max_window`` windows in
        `reference_span` (Gaussian theory when it holds fewer than 4); 3.0 is the paper's value.
    initial_window : int, optional
        L0, default `max_window`.
    hop : int, optional
        Samples between window centres, default ``max(1, min_window // 20)``.
    estimator : str, default "totdev"
        Static estimator per window; ``min_window == max_window`` with "oadev" is DAVAR.
    taus : optional
        As for :func:`davar` (default octave up to ``max_window/4``).
    bias_correction : bool, default False
        Divide each window's TOTVAR by ``1 - a tau/T_window`` for the noise classes identified
        on the whole record.
    reference_span : (int, int), optional
        Sample range (start, stop) of the calm reference for ``threshold="auto"``; default the
        last third of the record.
    progress : callable or True, optional
        As for :func:`davar`.

    Returns
    -------
    DynamicResult
    """
    lo = None if min_window is None else as_count("min_window", min_window, 4)
    arr, dt, r = _record(data, lo or 4), as_data_type(data_type), as_rate(rate)
    n = len(arr)
    dlo, dhi = default_windows(n)
    lo = None if lo is None else as_count("min_window", lo, 4, n)
    hi = dhi if max_window is None else as_count("max_window", max_window, 4, n)
    lo = min(dlo, hi) if lo is None else lo
    if max_window is None:
        hi = max(hi, lo)
    if lo > hi:
        raise InvalidArgumentError(f"min_window={lo} must be <= max_window={hi}")
    hop = max(1, lo // 20) if hop is None else as_count("hop", hop, 1, n)
    init = hi if initial_window is None else as_count("initial_window", initial_window, 4, n)
    if window_step is None:
        step = 2.0 * hop * (hi - lo) / lo
    else:
        if isinstance(window_step, bool) or not isinstance(window_step, (numbers.Real, np.floating, np.integer)):
            raise InvalidArgumentError(f"window_step={window_step!r} must be a number of samples")
        step = float(window_step)
    est = _estimator(estimator)
    if isinstance(threshold, str):
        if threshold != "auto":
            raise InvalidArgumentError(f"threshold={threshold!r} must be a number or 'auto'")
        span = None
        if reference_span is not None:
            try:
                a, b = (as_count("reference_span", v, 0, n) for v in reference_span)
            except (TypeError, ValueError):
                raise InvalidArgumentError(
                    f"reference_span={reference_span!r} must be (start, stop) sample indices with 0 <= start < stop <= {n}"
                ) from None
            if a >= b:
                raise InvalidArgumentError(f"reference_span={reference_span!r} must satisfy 0 <= start < stop <= {n}")
            span = (a, b)
        k = float(_core.auto_threshold(arr, dt, hi, span))
    elif isinstance(threshold, bool) or not isinstance(threshold, (numbers.Real, np.floating, np.integer)):
        raise InvalidArgumentError(f"threshold={threshold!r} must be a number or 'auto'")
    else:
        k = float(threshold)
    start, length, kurt = _core.schedule_adaptive(arr, dt, lo, hi, step, k, init, hop)
    params = ScheduleParams(method="kdtvar", hop=hop, min_window=lo, max_window=hi, window_step=step, threshold=k,
                            threshold_arg=threshold, initial_window=init)
    return _run(arr, r, dt, est, start, length, kurt, taus, hi, params, progress, bias_correction)
