"""Numerics with a large bias and a drift: OADEV and TOTDEV against an exact reference.

The record is y_k = b + a k + w_k with b = 1e4 (noise std 1) and a = 2^-13 per sample. Every
statistic here is linear in the data before squaring, so each term splits into the bias part
(exactly zero), the drift part (exact integers times a) and the noise part (formed from the
small noise alone); the reference adds them and squares. The record handed to dynavar is the
rounded sum, whose rounding (about 1e-12 per sample) moves the statistics by far less than the
tolerance.
"""

import numpy as np
import pytest

import dynavar

A = 2.0**-13
B = 1.0e4


def make(n, seed=5):
    w = np.random.default_rng(seed).standard_normal(n)
    k = np.arange(n, dtype=np.int64)
    y = B + A * k + w
    return y, w, k


def oadev_reference(w, k, m):
    cw = np.concatenate([[0.0], np.cumsum(w)])
    ck = np.concatenate([[0], np.cumsum(k)])
    n = len(w) + 1
    i = np.arange(0, n - 2 * m)
    dn = (cw[i + 2 * m] - cw[i + m]) - (cw[i + m] - cw[i])
    dk = (ck[i + 2 * m] - ck[i + m]) - (ck[i + m] - ck[i])  # exact integers
    d = dn + A * dk.astype(np.float64)
    return np.sqrt(np.sum(d * d) / (2.0 * m * m * len(i))), d


def totdev_reference(w, k, m, interior):
    """Interior terms are the OAVAR terms; the 2m-2 reflected ones are built from the
    even-reflected rates (see test_gaps.total_rate_terms)."""
    M = len(w)
    s = np.sum(interior * interior)
    cnt = len(interior)
    ext_w = np.concatenate([w[: M - 1][::-1], w, w[::-1][: M - 1]])
    ext_k = np.concatenate([k[: M - 1][::-1], k, k[::-1][: M - 1]])
    off = M - 2
    # block sums of the extended rates through cumulative sums of the (small) noise and of the
    # integer drift index, so every reflected term costs O(1)
    cw = np.concatenate([[0.0], np.cumsum(ext_w)])
    ck = np.concatenate([[0], np.cumsum(ext_k)])
    i = np.array(list(range(1, m)) + list(range(M + 1 - m, M)), dtype=np.int64)
    a, c, b = i - m + 1 + off, i + 1 + off, i + m + 1 + off
    dn = (cw[b] - cw[c]) - (cw[c] - cw[a])
    dk = (ck[b] - ck[c]) - (ck[c] - ck[a])
    d = dn + A * dk.astype(np.float64)
    s += np.sum(d * d)
    cnt += len(i)
    assert cnt == M - 1  # N - 2 terms
    return np.sqrt(s / (2.0 * m * m * cnt))


def check(n):
    y, w, k = make(n)
    o = dynavar.oadev(y, taus="octave")
    t = dynavar.totdev(y, taus="octave")
    for m, dev in zip(o.m, o.devs):
        want, _ = oadev_reference(w, k, int(m))
        assert abs(dev / want - 1) < 1e-9, (m, dev, want)
    for m, dev in zip(t.m, t.devs):
        m = int(m)
        _, interior = oadev_reference(w, k, m)
        want = totdev_reference(w, k, m, interior)
        assert abs(dev / want - 1) < 1e-9, (m, dev, want)


def test_bias_and_drift_1e6():
    check(1_000_000)


@pytest.mark.slow
def test_bias_and_drift_1e7():
    check(10_000_000)
