"""Simulation with known truth: each noise term's AVAR against its closed form (docs/algorithms.md
section 5), the humps of the Markov and sinusoid terms, reproducibility, the paper's scenarios."""

import math

import numpy as np
import pytest

import dynavar
from dynavar import simulate
from dynavar.units import to_report_factor

RATE = 100.0


SEEDS = [11, 12, 13, 14, 15]


def pooled_covered(make, taus, theory, alpha, family_level=0.99):
    """Average the AVAR of five seeded records; at every tau the closed form must lie inside the
    chi-square interval of that average (EDF summed over the records), at a family-wise level
    over the taus (Bonferroni)."""
    avars, edfs = [], []
    for seed in SEEDS:
        res = dynavar.oadev(make(seed), rate=RATE, taus=taus)
        ci = dynavar.confidence(res, alpha=alpha)
        avars.append(res.devs**2)
        edfs.append(ci.edf)
    avar = np.mean(avars, axis=0)
    edf = np.sum(edfs, axis=0)
    level = 1 - (1 - family_level) / len(avar)
    lo, hi = dynavar.confidence.__globals__["interval"](np.sqrt(avar), edf, level)
    th = np.asarray(theory(res.taus))
    return (lo <= th) & (th <= hi)


def test_white_rate_noise_closed_form():
    N = 0.01 * 60  # deg/h*sqrt(s)
    ok = pooled_covered(lambda s: simulate.gyro(2**17, RATE, N=0.01, seed=s).data, "octave", lambda t: N / np.sqrt(t), 0)
    assert ok.all()


def test_white_angle_noise_closed_form():
    Q = 10.0 / to_report_factor("Q", "deg/h")
    # differenced white angle noise: AVAR = 3 Q^2 / tau^2 exactly (m >= 1)
    ok = pooled_covered(lambda s: simulate.gyro(2**17, RATE, Q=10.0, seed=s).data, RATE ** -1 * 2.0 ** np.arange(0, 9),
                        lambda t: np.sqrt(3) * Q / t, 2)
    assert ok.all()


def test_rate_random_walk_closed_form():
    K = 5.0 / 60  # deg/h/sqrt(s)
    tau0 = 1 / RATE
    # discrete random walk of steps K sqrt(tau0): AVAR = K^2 tau/3 + K^2 tau0^2/(6 tau)
    ok = pooled_covered(lambda s: simulate.gyro(2**17, RATE, K=5.0, seed=s).data, "octave",
                        lambda t: np.sqrt(K**2 * t / 3 + K**2 * tau0**2 / (6 * t)), -2)
    assert ok.all()


def test_flicker_rate_noise_closed_form():
    level = np.sqrt(2 * math.log(2) / math.pi) * 0.5
    # (2 ln2/pi) B^2 is the flicker floor for tau0 << tau << T: m = 16 .. N/64 here. Below that
    # the discrete process sits above its asymptote (measured over 20 seeds: +44 % at m = 1,
    # +15 % at 2, +5 % at 4, +1.6 % at 8, within 0.5 % from 16 on), which the pooled interval of
    # five records (EDF ~1e5 at m = 8) resolves.
    ok = pooled_covered(lambda s: simulate.gyro(2**17, RATE, B=0.5, seed=s).data, RATE ** -1 * 2.0 ** np.arange(4, 12),
                        lambda t: np.full(len(t), level), -1)
    assert ok.all()


def test_ramp_closed_form_is_exact():
    g = simulate.gyro(10_000, RATE, R=7.0, units="deg/h")
    res = dynavar.oadev(g.data, rate=RATE)
    R = 7.0 / 3600  # deg/h/s
    np.testing.assert_allclose(res.devs, R * res.taus / np.sqrt(2), rtol=1e-9)


def test_markov_and_sinusoid_humps():
    y = simulate.markov(2**18, RATE, std=1.0, tc=2.0, seed=3)
    res = dynavar.oadev(y, rate=RATE, taus="all" if False else RATE ** -1 * np.unique(np.logspace(0, 4, 120).astype(int)))
    assert abs(res.taus[np.argmax(res.devs)] / (1.89 * 2.0) - 1) < 0.2
    f0 = 0.5
    s = simulate.sinusoid(2**16, RATE, amplitude=1.0, frequency=f0)
    res = dynavar.oadev(s, rate=RATE, taus=RATE ** -1 * np.arange(10, 200))
    assert abs(res.taus[np.argmax(res.devs)] * f0 / 0.371 - 1) < 0.05


def test_simulation_is_reproducible():
    a = simulate.gyro(1000, RATE, N=0.1, B=0.1, K=0.1, Q=1.0, seed=5).data
    b = simulate.gyro(1000, RATE, N=0.1, B=0.1, K=0.1, Q=1.0, seed=5).data
    c = simulate.gyro(1000, RATE, N=0.1, B=0.1, K=0.1, Q=1.0, seed=6).data
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_fog_startup_truth_and_transient():
    sim = simulate.fog_startup(seed=2)
    assert len(sim.data) == 9780 and sim.rate == pytest.approx(1 / 0.3)
    assert sim.truth["N"].shape == (9780,) and np.all(sim.truth["N"][6000:] == 0.0103)
    assert sim.truth["N"][0] == pytest.approx(3 * 0.0103)
    # the warm-up drift settles: early mean far above the late mean
    assert sim.data[:300].mean() - sim.data[-3000:].mean() > 10
    with pytest.raises(ValueError, match="unknown parameters"):
        simulate.fog_startup(bogus=1)


def test_gyro_startup_option():
    s = simulate.gyro(5000, 10.0, N=0.01, seed=1, startup=dict(drift0=5.0, drift_tc=50.0, noise_gain0=2.0, noise_tc=100.0))
    assert s.truth["N"][0] == pytest.approx(0.02) and s.truth["N"][-1] == pytest.approx(0.01 * (1 + np.exp(-499.9 / 100)), rel=1e-6)
    base = simulate.gyro(5000, 10.0, N=0.01, seed=1)
    diff = s.data - base.data  # the drift plus the extra noise of the gain
    assert diff[:100].mean() > 3.5 and abs(diff[-1000:].mean()) < 0.1
    assert np.std(diff[:100] - 5 * np.exp(-np.arange(100) / 10.0 / 50.0)) > np.std(diff[-1000:])
