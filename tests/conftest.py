import pathlib

import numpy as np
import pytest

DATA = pathlib.Path(__file__).parent / "data"
SHARED = pathlib.Path(__file__).resolve().parents[2] / "shared"


def nbs14_1000():
    """NIST SP 1065 1000-point test set: n_0 = 1234567890, n_{i+1} = 16807 n_i mod (2^31 - 1)."""
    n = 1234567890
    out = []
    for _ in range(1000):
        out.append(n / 2147483647)
        n = (16807 * n) % 2147483647
    return np.array(out)


@pytest.fixture(scope="session")
def nbs14():
    return nbs14_1000()


def flicker(n, rng):
    """Flicker (1/f) noise by spectral shaping of white noise (test data only)."""
    w = rng.standard_normal(n)
    f = np.fft.rfftfreq(n)
    f[0] = f[1]
    return np.fft.irfft(np.fft.rfft(w) / np.sqrt(f), n)


def noise_kinds(n, seed):
    rng = np.random.default_rng(seed)
    return {
        "white": rng.standard_normal(n),
        "random_walk": np.cumsum(rng.standard_normal(n)),
        "flicker": flicker(n, rng),
    }
