"""``dynavar demo``: the paper's two scenarios recomputed, K-DTVAR against DAVAR, in one report.

Figures follow the paper's numbering (Wang, Zhu and Li 2016): 3 the paper-step data, 4 its
K-DTVAR surface, 5 kurtosis and window length, 6 and 7 the tracked N and B against the truth;
9 and 10 the FOG start-up surfaces (K-DTVAR, DAVAR), 11 kurtosis and window length, 12 the
coefficients over time, 13 B in the stationary part. Table 1 is the localisation of the two
changes, Table 2 the stationary coefficients against the truth (the paper had a reference row
where we have the known truth).
"""

from __future__ import annotations

import datetime
import html
import pathlib
import shutil
import tempfile
import time

import numpy as np

from . import __version__, paper, plots
from .report import CSS, number, png_tag


def _fig_data(sim, title, unit):
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.2))
    ax.plot(sim.t, sim.data, lw=0.4, color="C0")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"rate [{unit}]")
    ax.set_title(title)
    fig.tight_layout()
    return fig


def _fig_track(cases, key, truth, title, ylabel):
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.6))
    if truth is not None:
        ax.plot(np.arange(len(truth)), truth, "k--", lw=1.2, label="truth")
    for i, (name, c) in enumerate(cases.items()):
        r = c["result"]
        ax.plot((r.start + r.length / 2) / r.rate, getattr(c["fit"], key), lw=1, color=f"C{i}", label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def run(out_dir: str | None = None, seed: int = 1, log=print) -> pathlib.Path:
    out = pathlib.Path(out_dir or "dynavar-demo")
    parent = out.parent if str(out.parent) else pathlib.Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=".dynavar-demo-", dir=parent))
    t0 = time.monotonic()
    try:
        sim, cases = paper.step_case(seed)
        fsim, ftruth, fcases = paper.fog_case(seed)
        kd, fkd = cases["K-DTVAR"], fcases["K-DTVAR"]
        figs = []

        def save(fig, name, caption):
            plots.save(fig, tmp / name)
            figs.append((name, caption))

        save(_fig_data(sim, "Fig. 3: paper-step record (sigma 1, 2 on 1000..2999, 1)", "rate unit"), "fig03_step_data.png", "Fig. 3")
        save(plots.surface3d(kd["result"], "rate unit", "Fig. 4: K-DTVAR of the paper-step record"), "fig04_step_kdtvar.png", "Fig. 4")
        save(plots.window(kd["result"], "Fig. 5: kurtosis and window length"), "fig05_step_window.png", "Fig. 5")
        save(_fig_track(cases, "N", sim.truth["N"], "Fig. 6: tracked angle random walk N", "N [rate unit x sqrt(s)]"), "fig06_step_N.png", "Fig. 6")
        save(_fig_track(cases, "B", None, "Fig. 7: tracked bias instability B (truth 0)", "B [rate unit]"), "fig07_step_B.png", "Fig. 7")
        save(plots.surface3d(fkd["result"], "deg/h", "Fig. 9: K-DTVAR of the FOG start-up record"), "fig09_fog_kdtvar.png", "Fig. 9")
        save(plots.surface3d(fcases["DAVAR-1201"]["result"], "deg/h", "Fig. 10: DAVAR-1201 of the FOG start-up record"), "fig10_fog_davar.png", "Fig. 10")
        save(plots.window(fkd["result"], "Fig. 11: kurtosis and window length (FOG)"), "fig11_fog_window.png", "Fig. 11")
        save(plots.coefficients(fkd["result"], fkd["fit"], "Fig. 12: noise coefficients over time (K-DTVAR)"), "fig12_fog_coefficients.png", "Fig. 12")
        plt = plots.pyplot()
        fig, ax = plt.subplots(figsize=(8, 3.6))
        for i, (n, c) in enumerate(fcases.items()):
            r = c["result"]
            m = c["stationary"]
            ax.plot(((r.start + r.length / 2) / r.rate)[m], np.asarray(c["fit"].B)[m], lw=1, color=f"C{i}", label=n)
        ax.axhline(ftruth["B"], color="k", ls="--", lw=1.2, label=f"truth {ftruth['B']} deg/h")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("B [deg/h]")
        ax.set_title("Fig. 13: bias instability in the stationary part")
        ax.legend(fontsize=8)
        fig.tight_layout()
        save(fig, "fig13_fog_B.png", "Fig. 13")

        rows1 = "".join(
            f"<tr><td class='l'>{html.escape(n)}</td><td>{number(c['up'])}</td><td>{number(c['down'])}</td>"
            + "".join(f"<td>{number(c['errors'][t])}</td>" for t in paper.ERROR_TAUS) + "</tr>"
            for n, c in cases.items())
        rows2 = "<tr><td class='l'>truth</td>" + "".join(f"<td>{number(ftruth[k])}</td>" for k in "QNBKR") + "</tr>" + "".join(
            f"<tr><td class='l'>{html.escape(n)}</td>" + "".join(
                f"<td>{number(c['coeffs'][k])} ({100 * (c['coeffs'][k] / ftruth[k] - 1):+.0f} %)</td>" for k in "QNBKR") + "</tr>"
            for n, c in fcases.items())
        parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>dynavar demo: K-DTVAR versus DAVAR</title><style>{CSS}</style></head><body>",
                 "<h1>dynavar demo: K-DTVAR versus DAVAR</h1>",
                 f"<p>The two scenarios of Wang, Zhu and Li (2016), simulated with known truth (seed {seed}) and analysed by "
                 "DAVAR with a short and a long window, DTVAR (total variance on a fixed window) and K-DTVAR (kurtosis-adaptive "
                 f"window, total variance). dynavar {html.escape(__version__)}, "
                 f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M UTC}. The study over many seeds is in "
                 "docs/validation.md (benchmarks/paper_study.py).</p>",
                 "<h2>Table 1: localisation of the changes at 1000 and 3000 s (paper-step)</h2>",
                 "<table><tr><th class='l'>method</th><th>change found at (1000)</th><th>change found at (3000)</th>"
                 + "".join(f"<th>calm error tau={t:g} s</th>" for t in paper.ERROR_TAUS) + f"</tr>{rows1}</table>",
                 "<p>Found at: the first window centre where the tracked N crosses sqrt((1+4)/2) (see dynavar.paper). "
                 "Calm error: RMS relative error of the deviation against 1/sqrt(tau) in windows that lie in a calm stretch. "
                 "The paper's Table 1 reports 800/3200 (DAVAR-401), 820/3190 (K-DTVAR) and 600/3400 (DAVAR-801) as the start "
                 "and end of the transition.</p>",
                 "<h2>Table 2: stationary coefficients (FOG start-up, after sample 6000) against the truth</h2>",
                 "<table><tr><th class='l'>method</th><th>Q [urad]</th><th>N [deg/sqrt(h)]</th><th>B [deg/h]</th>"
                 f"<th>K [deg/h^1.5]</th><th>R [deg/h^2]</th></tr>{rows2}</table>"]
        for name, cap in figs:
            parts.append(f"<h2>{html.escape(cap)}</h2>{png_tag(tmp / name)}")
        parts.append("</body></html>")
        (tmp / "report.html").write_text("".join(parts), encoding="utf-8")
        out.mkdir(parents=True, exist_ok=True)
        for p in tmp.iterdir():
            p.replace(out / p.name)
        log(f"dynavar demo: paper-step and fog-startup (seed {seed}) with DAVAR-401/801/1201, DTVAR-801 and K-DTVAR "
            f"in {time.monotonic() - t0:.1f} s")
        log(f"{'method':<11} {'found@1000':>11} {'found@3000':>11} {'err tau=1':>10} {'tau=8':>7} {'tau=64':>7}")
        for n, c in cases.items():
            e = c["errors"]
            log(f"{n:<11} {c['up']:>11.0f} {c['down']:>11.0f} {e[1.0]:>10.3f} {e[8.0]:>7.3f} {e[64.0]:>7.3f}")
        log(f"report: {out / 'report.html'}")
        return out / "report.html"
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
