"""Real-time drift compensation of a FOG start-up with live K-DTVAR coefficients.

The paper's use of K-DTVAR (Wang, Zhu and Li 2016, section 1): extract the stochastic error
coefficients in real time, so that start-up drift is compensated with the noise as it is now,
not with a model of the whole record. This script plays the simulated FOG start-up
(`dynavar.simulate.fog_startup`: an exponentially settling drift and a noise intensity that
decays to the paper's Table 2 values) sample by sample through a `KdtvarStream` and feeds a
scalar Kalman filter that estimates the drift as a random walk: process noise K^2 tau0 from the
rate random walk K, measurement noise N^2 / tau0 from the angle random walk N. Two tunings are
compared against the known drift:

* live: N and K from the latest epoch the stream has emitted (causal: an epoch is known once its
  window is complete);
* whole record: N and K fitted once on the whole record (the static TOTDEV curve), as a model
  built from history would give them.

    python examples/realtime_compensation.py [--seed 1]

It prints the RMS difference between each drift estimate and the simulated warm-up drift
(``drift0 exp(-t / drift_tc)``) over the warm-up and over the settled part. The simulated gyro
also has its own bias instability, rate random walk and ramp, which both filters rightly
follow: they are part of that difference, so the figures compare the two tunings, they are not
the filters' errors. On the seeds tried (1-3) the two tunings come out within a few per cent of
each other, the live one ahead on most; the live coefficients show the warm-up (K two to ten
times its settled value) that the whole-record model averages away.
"""

from __future__ import annotations

import argparse

import numpy as np

import dynavar


def kalman(y, tau0, n_of, k_of):
    """Drift estimate of each sample: random walk b (variance K^2 tau0 per step) seen in white
    noise (variance N^2 / tau0); N and K per sample from `n_of(i)`, `k_of(i)`."""
    b, p = y[0], n_of(0) ** 2 / tau0
    out = np.empty_like(y)
    for i, v in enumerate(y):
        p += k_of(i) ** 2 * tau0
        r = n_of(i) ** 2 / tau0
        g = p / (p + r)
        b += g * (v - b)
        p *= 1 - g
        out[i] = b
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    sim = dynavar.simulate.fog_startup(seed=a.seed)
    y, rate = sim.data, sim.rate
    tau0 = 1 / rate
    p = sim.meta
    t = np.arange(y.size) * tau0
    drift = p["drift0"] * np.exp(-t / p["drift_tc"])

    # live: the stream's epochs as they come out; coefficients in the data's unit (deg/h)
    s = dynavar.KdtvarStream(rate, min_window=300, max_window=1200, threshold=3.3, calibration=1200,
                             fit=dict(units=None, terms="NBK"))
    known_at, live_n, live_k = [], [], []
    for i in range(0, y.size, 32):  # chunks of 32 samples (~10 s) as a logger would send them
        r = s.push(y[i : i + 32])
        if len(r.epochs):
            known_at += [min(i + 32, y.size)] * len(r.epochs)
            live_n += list(r.fit.N)
            live_k += list(r.fit.K)
    known_at = np.array(known_at)
    first = known_at[0]

    def latest(values, fallback):
        values = np.asarray(values)
        def at(i):
            j = np.searchsorted(known_at, i, side="right") - 1
            return fallback if j < 0 else max(values[j], 1e-12)
        return at

    # whole record: one fit of the static TOTDEV curve
    whole = dynavar.fit_noise(dynavar.totdev(y, rate), units=None, terms="NBK")
    est_live = kalman(y, tau0, latest(live_n, whole.N), latest(live_k, whole.K))
    est_whole = kalman(y, tau0, lambda i: whole.N, lambda i: whole.K)

    warm = (t < p["settle"] * tau0) & (np.arange(y.size) >= first)
    calm = t >= p["settle"] * tau0
    rms = lambda e, m: float(np.sqrt(np.mean(e[m] ** 2)))
    print(f"FOG start-up, {y.size} samples at {rate:.3g} Hz; live coefficients from sample {first} ({first * tau0:.0f} s) on")
    print(f"whole-record model: N = {whole.N:.4g} (deg/h) sqrt(s), K = {whole.K:.4g} (deg/h)/sqrt(s)")
    print(f"live K during warm-up: median {np.median(live_k[: max(1, len(live_k) // 3)]):.4g}, settled: {np.median(live_k[-len(live_k) // 3:]):.4g}")
    print(f"{'RMS difference from the warm-up drift (deg/h)':46s} {'warm-up':>9s} {'settled':>9s}")
    print(f"{'live K-DTVAR coefficients':46s} {rms(est_live - drift, warm):9.4f} {rms(est_live - drift, calm):9.4f}")
    print(f"{'whole-record model':46s} {rms(est_whole - drift, warm):9.4f} {rms(est_whole - drift, calm):9.4f}")


if __name__ == "__main__":
    main()
