"""The analysis behind ``dynavar analyze``: per axis, the static deviation with intervals and
fitted coefficients, the dynamic surface with per-epoch coefficients, and the files of the
output directory (written to a temporary directory and moved into place at the end)."""

from __future__ import annotations

import csv
import json
import os
import pathlib
import shutil
import tempfile
import warnings
from dataclasses import dataclass

import numpy as np

from . import __version__
from .confidence import confidence
from .dynamic import davar, kdtvar
from .errors import InvalidArgumentError
from .noise import fit_noise
from .static import oadev
from .units import TERMS

UNIT_SUFFIXES = {"_dps": "deg/s", "_degs": "deg/s", "_deg_s": "deg/s", "_dph": "deg/h", "_degh": "deg/h",
                 "_deg_h": "deg/h", "_rads": "rad/s", "_rad_s": "rad/s", "_rps": "rad/s"}


def units_from_name(name: str):
    low = name.lower()
    for suf, u in UNIT_SUFFIXES.items():
        if low.endswith(suf):
            return u
    return None


@dataclass
class Options:
    rate: float | None = None
    columns: list | None = None
    data_type: str = "rate"
    units: str | None = None
    method: str = "kdtvar"
    window: int | None = None
    min_window: int | None = None
    max_window: int | None = None
    window_step: float | None = None
    threshold: object = "auto"
    hop: int | None = None


@dataclass
class AxisResult:
    name: str
    units: str
    data: np.ndarray
    static: object
    ci: object
    fit: object
    dynamic: object = None
    dfit: object = None
    verdict: str = ""


def default_windows(n: int):
    """Windows for a record of n samples: max = n/10 (at least 64), min = max/4."""
    hi = max(64, n // 10)
    hi = min(hi, n)
    return max(16, hi // 4), hi


def _verdict(r, dfit, terms) -> str:
    if r is None or dfit is None or len(r.epochs) < 10:
        return "not assessed (static analysis or too few windows)"
    E = len(r.epochs)
    early = slice(0, max(1, E // 5))
    late = slice(E // 2, E)
    moved = []
    for k in terms:
        v = np.asarray(getattr(dfit, k), dtype=float)
        a, b = np.nanmedian(v[early]), np.nanmedian(v[late])
        spread = np.nanpercentile(v[late], 84) - np.nanpercentile(v[late], 16)
        if np.isfinite(a) and np.isfinite(b) and spread > 0 and abs(a - b) > 1.5 * spread and abs(a - b) > 0.2 * abs(b):
            moved.append(f"{k} {a:.3g} -> {b:.3g}")
    if moved:
        return "start-up transient: " + ", ".join(moved) + " (first fifth of the record against its second half)"
    return "stationary within the scatter of the per-window fits"


def analyze_axis(name, y, rate, opts: Options, progress=None) -> AxisResult:
    units = opts.units or units_from_name(name) or "deg/h"
    dt = "freq" if opts.data_type in ("rate", "freq") else "phase"
    static = oadev(y, rate=rate, data_type=dt, taus="octave")
    ci = confidence(static)
    fit = fit_noise(static, units=units, terms=TERMS, alpha=ci.alpha)  # the classes the intervals used
    res = AxisResult(name, units, y, static, ci, fit)
    if opts.method == "static":
        res.verdict = _verdict(None, None, TERMS)
        return res
    n = len(y)
    if opts.method == "davar":
        w = opts.window or default_windows(n)[1]
        r = davar(y, rate=rate, data_type=dt, window=w, hop=opts.hop, progress=progress)
    else:
        lo, hi = opts.min_window, opts.max_window
        if opts.window is not None and lo is None and hi is None:
            lo = hi = opts.window
        if lo is None or hi is None:
            dlo, dhi = default_windows(n)
            lo = lo if lo is not None else min(dlo, hi if hi is not None else dlo)
            hi = hi if hi is not None else max(dhi, lo)
        r = kdtvar(y, rate=rate, data_type=dt, min_window=lo, max_window=hi, window_step=opts.window_step,
                   threshold=opts.threshold, hop=opts.hop, progress=progress)
    terms = "QNBK" if len(r.taus) >= 6 else "NB"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dfit = r.fit_noise(units=units, terms=terms)
    res.dynamic, res.dfit = r, dfit
    res.verdict = _verdict(r, dfit, terms)
    return res


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(type(o))


def write_outputs(results, record, rate, opts: Options, out_dir, progress_note=None):
    """Write every output into a temporary directory beside `out_dir`, then move them in."""
    from . import plots, report

    warnings.filterwarnings("ignore", module="matplotlib")

    out = pathlib.Path(out_dir)
    parent = out.parent if out.parent != pathlib.Path("") else pathlib.Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=".dynavar-", dir=parent))
    try:
        figures = {}
        for a in results:
            safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in a.name)
            f = f"adev_{safe}.png"
            plots.save(plots.adev(a.static, a.ci, a.fit, a.units, f"{a.name}: static {a.static.estimator}"), tmp / f)
            figures.setdefault(a.name, []).append(f)
            if a.dynamic is not None:
                r = a.dynamic
                for kind, fig in (
                    ("surface", plots.surface3d(r, a.units, f"{a.name}: {r.params['method'].upper()} ({r.estimator})")),
                    ("heatmap", plots.heatmap(r, a.units, f"{a.name}: dynamic {r.estimator}")),
                    ("window", plots.window(r, f"{a.name}: window kurtosis and length")),
                    ("coefficients", plots.coefficients(r, a.dfit, f"{a.name}: noise coefficients per window")),
                ):
                    f = f"{kind}_{safe}.png"
                    plots.save(fig, tmp / f)
                    figures[a.name].append(f)
        # surface.csv and coefficients.csv
        with open(tmp / "surface.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["axis", "epoch_s", "tau_s", "dev", "n"])
            for a in results:
                if a.dynamic is None:
                    for t, d, n in zip(a.static.taus, a.static.devs, a.static.ns):
                        w.writerow([a.name, "", f"{t:.10g}", f"{d:.10g}", int(n)])
                    continue
                r = a.dynamic
                for e in range(len(r.epochs)):
                    for j in range(len(r.taus)):
                        w.writerow([a.name, f"{r.epochs[e]:.10g}", f"{r.taus[j]:.10g}", f"{r.devs[e, j]:.10g}", int(r.ns[e, j])])
        with open(tmp / "coefficients.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            head = ["axis", "epoch_s", "start", "length", "kurtosis"]
            for k in TERMS:
                head += [k, f"{k}_sd"]
            w.writerow(head + ["units"])
            for a in results:
                if a.dynamic is None:
                    row = [a.name, "", "", a.static.n_samples, ""]
                    for k in TERMS:
                        row += [f"{getattr(a.fit, k):.8g}", f"{a.fit.uncertainty[k]:.8g}"]
                    w.writerow(row + [a.units])
                    continue
                r, f = a.dynamic, a.dfit
                for e in range(len(r.epochs)):
                    row = [a.name, f"{r.epochs[e]:.10g}", int(r.start[e]), int(r.length[e]), f"{r.kurtosis[e]:.8g}"]
                    for k in TERMS:
                        row += [f"{np.asarray(getattr(f, k))[e]:.8g}", f"{np.asarray(f.uncertainty[k])[e]:.8g}"]
                    w.writerow(row + [a.units])
        # kalibr.yaml
        lines = ["# IMU noise parameters for Kalibr, from dynavar's static fit (largest axis value)"]
        angular = [a for a in results if a.units != "1"]
        if angular:
            ks = {a.name: a.fit.to_kalibr() for a in angular}
            nd = max(v["gyroscope_noise_density"] for v in ks.values())
            rw = max(v["gyroscope_random_walk"] for v in ks.values())
            for n, v in ks.items():
                lines.append(f"# {n}: noise density {v['gyroscope_noise_density']:.6e} rad/s/sqrt(Hz), random walk {v['gyroscope_random_walk']:.6e} rad/s^2/sqrt(Hz)")
            lines += [f"gyroscope_noise_density: {nd:.6e}", f"gyroscope_random_walk: {rw:.6e}", f"update_rate: {rate:.6g}"]
        else:
            lines.append("# not available: the data are not in an angular rate unit")
        (tmp / "kalibr.yaml").write_text("\n".join(lines) + "\n")
        # summary.json
        summary = {
            "dynavar_version": __version__,
            "source": record.source,
            "notes": list(record.notes),
            "rate_hz": rate,
            "samples": record.n,
            "options": {k: v for k, v in vars(opts).items()},
            "axes": {},
        }
        for a in results:
            entry = {"units": a.units, "static": {"estimator": a.static.estimator, "taus_s": a.static.taus, "devs": a.static.devs,
                                                  "lo": a.ci.lo, "hi": a.ci.hi, "alpha": a.ci.alpha, "coefficients": a.fit.to_dict()},
                     "verdict": a.verdict}
            if a.dynamic is not None:
                r, f = a.dynamic, a.dfit
                entry["dynamic"] = {
                    "params": {k: (v if not isinstance(v, np.generic) else v.item()) for k, v in r.params.items()},
                    "estimator": r.estimator,
                    "epochs": len(r.epochs),
                    "taus_s": r.taus,
                    "window_samples": {"min": int(r.length.min()), "max": int(r.length.max())},
                    "coefficients_over_time": {
                        k: {"median": float(np.nanmedian(getattr(f, k))), "p05": float(np.nanpercentile(getattr(f, k), 5)),
                            "p95": float(np.nanpercentile(getattr(f, k), 95)), "unit": f.units[k]} for k in f.terms},
                }
            summary["axes"][a.name] = entry
        summary["files"] = sorted(["report.html", "summary.json", "surface.csv", "coefficients.csv", "kalibr.yaml"]
                                  + [f for fs in figures.values() for f in fs])
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default))
        (tmp / "report.html").write_text(report.render(results, record, rate, opts, figures, tmp), encoding="utf-8")
        # move into place
        out.mkdir(parents=True, exist_ok=True)
        for p in tmp.iterdir():
            os.replace(p, out / p.name)
        return summary
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def check_options(opts: Options, n: int):
    if opts.method not in ("kdtvar", "davar", "static"):
        raise InvalidArgumentError(f"--method={opts.method!r} is not one of 'kdtvar', 'davar', 'static'")
    if opts.min_window is not None and opts.max_window is not None and opts.min_window > opts.max_window:
        raise InvalidArgumentError(f"--min-window={opts.min_window} must be <= --max-window={opts.max_window}")
    if opts.rate is not None and not (np.isfinite(opts.rate) and opts.rate > 0):
        raise InvalidArgumentError(f"--rate={opts.rate:g} must be a finite number > 0 (Hz)")
    for name in ("window", "min_window", "max_window", "hop"):
        v = getattr(opts, name)
        if v is not None and v < 1:
            raise InvalidArgumentError(f"--{name.replace('_', '-')}={v} must be >= 1")
        if v is not None and name != "hop" and v > n:
            raise InvalidArgumentError(f"--{name.replace('_', '-')}={v} exceeds the record ({n} samples)")
    if n < 32:
        raise InvalidArgumentError(f"the record has {n} samples; at least 32 are needed for an analysis")
