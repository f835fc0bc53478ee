"""The paper's claims, measured: paper-step localisation and calm-stretch scatter over many seeds,
fog-startup coefficient errors against the truth, and a sweep of the K-DTVAR parameters.

    python benchmarks/paper_study.py                 # 50 + 20 seeds, writes docs/
    python benchmarks/paper_study.py --seeds 5 --fog-seeds 2 --out /tmp/study --no-docs

Writes ``paper_study.json`` and figures into --out (default docs/), and, unless --no-docs,
replaces the block between the paper-study markers in docs/validation.md with the tables.
Definitions are in :mod:`dynavar.paper`.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np

from dynavar import paper

ROOT = pathlib.Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- paper-study:begin -->", "<!-- paper-study:end -->"


def sweep(seeds):
    only = {"K-DTVAR": paper.STEP_METHODS["K-DTVAR"]}
    rows = []
    for thr in (3.0, 3.15, "auto"):
        for fac in (0.5, 1.0, 2.0):
            for hop in (10, 20, 40):
                step = 2 * hop * (801 - 401) / 401 * fac
                cases = [paper.step_case(s, only, threshold=thr, window_step=step, hop=hop) for s in seeds]
                v = paper.summarise_step(cases)["K-DTVAR"]
                rows.append(dict(threshold=thr, step_factor=fac, hop=hop, **v))
    return rows


def tables(step, fog, sw, n_step, n_fog):
    t = []
    t.append(f"### Paper-step over {n_step} seeds (localisation in samples, error = RMS relative error of the deviation in calm windows)\n")
    t.append("| method | change at 1000: bias | sd | change at 3000: bias | sd | not found | transition start | end | rise 10-90 % | fall 90-10 % | error tau=1 s | tau=8 s | tau=64 s |")
    t.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for n, v in step.items():
        t.append(f"| {n} | {v['up_bias']:+.1f} | {v['up_sd']:.1f} | {v['down_bias']:+.1f} | {v['down_sd']:.1f} | {v['missed']} | "
                 f"{v['start']:.0f} | {v['end']:.0f} | {v['rise']:.0f} | {v['fall']:.0f} | "
                 f"{v['err_tau1']:.3f} | {v['err_tau8']:.3f} | {v['err_tau64']:.3f} |")
    t.append(f"\n### Fog-startup over {n_fog} seeds: coefficients of the stationary part against the truth (mean relative error / RMS)\n")
    t.append("| method | Q | N | B | K | R |")
    t.append("|---|---|---|---|---|---|")
    for n, v in fog.items():
        t.append(f"| {n} | " + " | ".join(f"{100 * v[k]['mean']:+.0f} % / {100 * v[k]['rms']:.0f} %" for k in "QNBKR") + " |")
    t.append(f"\n### K-DTVAR parameter sweep over {len(sw) and sw[0].get('_seeds', n_step)} seeds\n")
    t.append("| threshold | window_step (x default) | hop | change at 1000: bias / sd | change at 3000: bias / sd | rise | fall | error tau=64 s |")
    t.append("|---|---|---|---|---|---|---|---|")
    for r in sw:
        t.append(f"| {r['threshold']} | {r['step_factor']:g} | {r['hop']} | {r['up_bias']:+.1f} / {r['up_sd']:.1f} | "
                 f"{r['down_bias']:+.1f} / {r['down_sd']:.1f} | {r['rise']:.0f} | {r['fall']:.0f} | {r['err_tau64']:.3f} |")
    return "\n".join(t)


def findings(d):
    """The plain-language reading of the numbers, written from them."""
    s, f = d["paper_step"], d["fog_startup"]
    k, a4, a8, dt = s["K-DTVAR"], s["DAVAR-401"], s["DAVAR-801"], s["DTVAR-801"]
    return f"""
### What holds and what does not

* **Tracking like the short window: mostly.** The transition K-DTVAR shows around each change
  (10 % to 90 % of the step, median over {d['seeds']} seeds) is {k['rise']:.0f} samples on the rise and
  {k['fall']:.0f} on the fall, against {a4['rise']:.0f}/{a4['fall']:.0f} for DAVAR-401 and
  {a8['rise']:.0f}/{a8['fall']:.0f} for DAVAR-801. Its transition starts at {k['start']:.0f} and ends at
  {k['end']:.0f} (DAVAR-401: {a4['start']:.0f}/{a4['end']:.0f}; DAVAR-801: {a8['start']:.0f}/{a8['end']:.0f}); the paper's
  Table 1 has 820/3190, 800/3200 and 600/3400. K-DTVAR is slower than the short window because
  its window only shrinks once the kurtosis of a mixed window has risen above the threshold. The
  change-point estimates (50 % crossings) are unbiased to within their scatter for every method.
* **Scatter like the long window: yes, but not better.** In the calm stretches the RMS error of
  the deviation at tau = 64 s is {k['err_tau64']:.3f} for K-DTVAR, {a8['err_tau64']:.3f} for DAVAR-801,
  {dt['err_tau64']:.3f} for DTVAR-801 and {a4['err_tau64']:.3f} for DAVAR-401: K-DTVAR is
  {100 * (1 - k['err_tau64'] / a4['err_tau64']):.0f} % below the short window and
  {100 * (k['err_tau64'] / a8['err_tau64'] - 1):+.0f} % against the long one. The total variance's gain over
  OADEV at this tau is {100 * (1 - dt['err_tau64'] / a8['err_tau64']):.0f} % (DTVAR-801 against DAVAR-801); K-DTVAR
  gives part of it back on the epochs where its window is shorter. The spec's note (k = 3.3
  beating DAVAR-801 by 15 % at 64 s) is not reproduced with this criterion.
* **FOG start-up (Table 2 with the truth instead of a reference row).** In the stationary part
  K-DTVAR and DAVAR-1201 are close and both far better than DAVAR-401 for K and R (long tau):
  K {100 * f['K-DTVAR']['K']['mean']:+.0f} % / {100 * f['DAVAR-1201']['K']['mean']:+.0f} % / {100 * f['DAVAR-401']['K']['mean']:+.0f} %,
  R {100 * f['K-DTVAR']['R']['mean']:+.0f} % / {100 * f['DAVAR-1201']['R']['mean']:+.0f} % / {100 * f['DAVAR-401']['R']['mean']:+.0f} %
  (K-DTVAR / DAVAR-1201 / DAVAR-401, mean relative error over {d['fog_seeds']} seeds). Q is not
  identifiable at tau0 = 0.3 s with these coefficients (its share of the ADEV at the shortest
  tau is about 7 %), whatever the method; all windowed methods underestimate K, since windows
  of 1201 samples (360 s) hold few independent long-tau averages.
* **Defaults.** In the sweep, k = 3.0 (the paper's literal Gaussian value) raises the long-tau
  error by roughly a fifth because the window shrinks on calm epochs; hop 10 makes the fall
  detection fragile (spurious early crossings multiply its spread); window-step factors 0.5 to 2
  change little. The defaults stay as specified: threshold "auto", hop `min_window // 20`, window
  step `2 hop (max - min) / min`.
"""


def figures(out, seed=0):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sim, cases = paper.step_case(seed)
    fig, ax = plt.subplots(figsize=(8, 4))
    t = np.arange(6000)
    ax.plot(t, sim.truth["N"], "k--", lw=1, label="truth")
    for name, c in cases.items():
        r = c["result"]
        ax.plot((r.start + r.length / 2) / r.rate, c["fit"].N, lw=1, label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("N [rate unit x sqrt(s)]")
    ax.set_title(f"paper-step, seed {seed}: tracked angle random walk")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "paper_step_N.png", dpi=130)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--fog-seeds", type=int, default=20)
    ap.add_argument("--sweep-seeds", type=int, default=30)
    ap.add_argument("--out", default=str(ROOT / "docs"))
    ap.add_argument("--no-docs", action="store_true", help="do not rewrite docs/validation.md")
    args = ap.parse_args(argv)
    out = pathlib.Path(args.out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    step = paper.summarise_step([paper.step_case(s) for s in range(args.seeds)])
    fog = paper.summarise_fog([paper.fog_case(s) for s in range(args.fog_seeds)])
    sw = sweep(range(args.sweep_seeds))
    for r in sw:
        r["_seeds"] = args.sweep_seeds
    figures(out / "figures")
    result = {"seeds": args.seeds, "fog_seeds": args.fog_seeds, "sweep_seeds": args.sweep_seeds,
              "paper_step": step, "fog_startup": fog, "sweep": sw, "seconds": time.time() - t0}
    (out / "paper_study.json").write_text(json.dumps(result, indent=2, default=str))
    text = tables(step, fog, sw, args.seeds, args.fog_seeds) + "\n" + findings(result)
    print(text)
    if not args.no_docs:
        doc = ROOT / "docs" / "validation.md"
        s = doc.read_text()
        if BEGIN in s and END in s:
            a, b = s.index(BEGIN) + len(BEGIN), s.index(END)
            s = s[:a] + "\n" + text + "\n" + s[b:]
            doc.write_text(s)
        else:
            print("docs/validation.md has no paper-study markers; not updated", file=sys.stderr)
    print(f"\n({time.time() - t0:.1f} s)")


if __name__ == "__main__":
    main()
