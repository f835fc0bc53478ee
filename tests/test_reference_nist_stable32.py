"""Published reference values: NIST SP 1065 (NBS14 1000-point set) and Stable32 tables."""

import numpy as np
import pytest

import dynavar
from conftest import DATA

# NIST SP 1065, 1000-point set, tau = 1, 10, 100 s (NIST SP 1065, the NBS14 1000-point set)
NIST = {
    "adev": [2.922319e-01, 9.965736e-02, 3.897804e-02],
    "oadev": [2.922319e-01, 9.159953e-02, 3.241343e-02],
    "mdev": [2.922319e-01, 6.172376e-02, 2.170921e-02],
    "totdev": [2.922319e-01, 9.134743e-02, 3.406530e-02],
}


@pytest.mark.parametrize("name", sorted(NIST))
@pytest.mark.parametrize("data_type", ["freq", "phase"])
def test_nbs14_published_values(nbs14, name, data_type):
    data = nbs14 if data_type == "freq" else np.concatenate([[0.0], np.cumsum(nbs14)])
    res = getattr(dynavar, name)(data, rate=1.0, data_type=data_type, taus=[1, 10, 100])
    np.testing.assert_allclose(res.taus, [1, 10, 100])
    np.testing.assert_allclose(res.devs, NIST[name], rtol=1e-6)


def _stable32():
    rows = {}
    for line in (DATA / "stable32_phase_dat_octave.txt").read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        est, af, n, alpha, lo, dev, hi = line.split()
        rows.setdefault(est, []).append((int(af), int(n), int(alpha), float(lo), float(dev), float(hi)))
    return rows


STABLE32 = _stable32()


@pytest.mark.parametrize("name", sorted(STABLE32))
def test_stable32_deviations_counts_and_intervals(nbs14, name):
    """PHASE.DAT (Stable32's sample, the NBS14 set as phase): every printed figure to 1e-3."""
    rows = STABLE32[name]
    afs = [r[0] for r in rows]
    fn = dynavar.totdev if name == "totdev" else getattr(dynavar, name)
    kw = {"bias_correction": True} if name == "totdev" else {}
    res = fn(nbs14, rate=1.0, taus=afs, **kw)
    np.testing.assert_array_equal(res.m, afs)
    np.testing.assert_array_equal(res.ns, [r[1] for r in rows])
    np.testing.assert_allclose(res.devs, [r[4] for r in rows], rtol=1e-3)
    # intervals with Stable32's noise classes
    ci = dynavar.confidence(res, level=0.683, alpha=[r[2] for r in rows])
    np.testing.assert_allclose(ci.lo, [r[3] for r in rows], rtol=1e-3)
    np.testing.assert_allclose(ci.hi, [r[5] for r in rows], rtol=1e-3)


@pytest.mark.parametrize("name", sorted(STABLE32))
def test_stable32_noise_classes_where_acf_applies(nbs14, name):
    """The lag-1 ACF method (>= 30 points at the factor) gives Stable32's class; the B1 fallback
    at the last factors is checked separately against its own theory."""
    rows = [r for r in STABLE32[name] if 1000 // r[0] >= 30]
    res = getattr(dynavar, name)(nbs14, taus=[r[0] for r in rows])
    ci = dynavar.confidence(res)
    np.testing.assert_array_equal(ci.alpha, [r[2] for r in rows])
