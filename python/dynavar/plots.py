"""Figures for papers and reports (matplotlib, Agg backend): labelled axes with units, log scales
where the field uses them. Each function draws into a new figure and returns it."""

from __future__ import annotations

import numpy as np

NAMES = {"Q": "angle quantisation Q", "N": "angle random walk N", "B": "bias instability B",
         "K": "rate random walk K", "R": "rate ramp R"}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _epoch_axis(r):
    t = r.epochs
    if t.max() > 3 * 3600:
        return t / 3600.0, "time [h]"
    if t.max() > 3 * 60:
        return t / 60.0, "time [min]"
    return t, "time [s]"


def surface3d(r, unit: str, title: str = ""):
    """The dynamic deviation as a surface over time and log tau (the paper's Figs. 4, 9, 10)."""
    plt = _plt()
    fig = plt.figure(figsize=(8, 5.5))
    ax = fig.add_subplot(111, projection="3d")
    t, tl = _epoch_axis(r)
    T, L = np.meshgrid(t, np.log10(r.taus), indexing="ij")
    Z = np.log10(np.where(r.devs > 0, r.devs, np.nan))
    ax.plot_surface(T, L, Z, cmap="viridis", linewidth=0, antialiased=True, rstride=max(1, len(t) // 150), cstride=1)
    ax.set_xlabel(tl)
    ax.set_ylabel("log10(tau / s)")
    ax.set_zlabel(f"log10(deviation / {unit})")
    ax.set_title(title or f"{r.params.get('method', '').upper()} ({r.estimator})")
    fig.tight_layout()
    return fig


def heatmap(r, unit: str, title: str = ""):
    """The same surface as a heat map: time on x, tau on a log y axis, colour = log deviation."""
    plt = _plt()
    from matplotlib.colors import LogNorm

    fig, ax = plt.subplots(figsize=(8, 4.5))
    t, tl = _epoch_axis(r)
    d = np.where(r.devs > 0, r.devs, np.nan)
    finite = d[np.isfinite(d)]
    norm = LogNorm(vmin=finite.min(), vmax=finite.max()) if finite.size else None
    m = ax.pcolormesh(t, r.taus, d.T, shading="nearest", cmap="viridis", norm=norm)
    ax.set_yscale("log")
    ax.set_xlabel(tl)
    ax.set_ylabel("averaging time tau [s]")
    fig.colorbar(m, ax=ax, label=f"{r.estimator} [{unit}]")
    ax.set_title(title or "dynamic deviation")
    fig.tight_layout()
    return fig


def window(r, title: str = ""):
    """Kurtosis and window length over time (the paper's Figs. 5, 11)."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    t, tl = _epoch_axis(r)
    a1.plot(t, r.kurtosis, lw=1, color="C0")
    thr = r.params.get("threshold")
    if thr is not None:
        a1.axhline(thr, color="C3", ls="--", lw=1, label=f"threshold k = {thr:.3g}")
        a1.legend(loc="upper right")
    a1.axhline(3.0, color="0.5", ls=":", lw=1)
    a1.set_ylabel("kurtosis m4/m2^2")
    a2.plot(t, r.length / r.rate, lw=1, color="C1")
    a2.set_ylabel("window length [s]")
    a2.set_xlabel(tl)
    a1.set_title(title or "window kurtosis and length")
    fig.tight_layout()
    return fig


def coefficients(r, fit, title: str = ""):
    """Each fitted IEEE-952 coefficient over time with its one-sigma band (Figs. 12, 13)."""
    plt = _plt()
    terms = fit.terms
    fig, axes = plt.subplots(len(terms), 1, figsize=(8, 1.9 * len(terms) + 0.6), sharex=True, squeeze=False)
    t, tl = _epoch_axis(r)
    for ax, k in zip(axes[:, 0], terms):
        v = np.asarray(getattr(fit, k), dtype=float)
        s = np.asarray(fit.uncertainty[k], dtype=float)
        ax.plot(t, v, lw=1, color="C0", label="fit per window")
        ok = np.isfinite(s)
        ax.fill_between(t, np.where(ok, v - s, np.nan), np.where(ok, v + s, np.nan), color="C0", alpha=0.25, lw=0, label="+-1 sigma")
        # robust limits: a few windows with a barely determined term must not flatten the rest
        lo_b = np.nanpercentile(np.where(ok, v - s, v), 2) if np.isfinite(v).any() else 0.0
        hi_b = np.nanpercentile(np.where(ok, v + s, v), 98) if np.isfinite(v).any() else 1.0
        if np.isfinite(lo_b) and np.isfinite(hi_b) and hi_b > lo_b:
            pad = 0.1 * (hi_b - lo_b)
            ax.set_ylim(max(lo_b - pad, 0.0 if np.nanmin(v) >= 0 else lo_b - pad), hi_b + pad)
        ax.set_ylabel(f"{k} [{fit.units[k]}]")
        ax.set_title(NAMES[k], fontsize=9, loc="left")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel(tl)
    fig.suptitle(title or "noise coefficients over time")
    fig.tight_layout()
    return fig


def adev(res, ci, fit, unit: str, title: str = ""):
    """Static deviation with confidence intervals, the fitted model and its asymptotes."""
    plt = _plt()
    from .noise import _LN2PI

    fig, ax = plt.subplots(figsize=(7, 5))
    yerr = np.vstack([res.devs - ci.lo, ci.hi - res.devs])
    ax.errorbar(res.taus, res.devs, yerr=yerr, fmt="o", ms=3, color="k", ecolor="0.5", capsize=2,
                label=f"{res.estimator} ({ci.level:.1%} interval)")
    tt = np.logspace(np.log10(res.taus[0]), np.log10(res.taus[-1]), 200)
    ax.plot(tt, fit.model_adev(tt), color="C3", lw=1.5, label="fitted IEEE-952 model")
    c = fit._internal
    shapes = {"Q": np.sqrt(3) * c["Q"] / tt, "N": c["N"] / np.sqrt(tt), "B": np.full_like(tt, np.sqrt(_LN2PI) * c["B"]),
              "K": c["K"] * np.sqrt(tt / 3), "R": c["R"] * tt / np.sqrt(2)}
    for i, k in enumerate("QNBKR"):
        if c[k] > 0:
            ax.plot(tt, shapes[k], ls="--", lw=1, color=f"C{i}", label=f"{k} = {getattr(fit, k):.4g} {fit.units[k]}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    lo = np.nanmin(ci.lo[ci.lo > 0]) if np.any(ci.lo > 0) else res.devs.min()
    ax.set_ylim(lo / 3, np.nanmax(ci.hi) * 3)
    ax.set_xlabel("averaging time tau [s]")
    ax.set_ylabel(f"Allan deviation [{unit}]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(title or "static Allan deviation")
    fig.tight_layout()
    return fig


def save(fig, path, dpi=150):
    fig.savefig(path, dpi=dpi)
    _plt().close(fig)
