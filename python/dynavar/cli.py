"""The ``dynavar`` command line."""

from __future__ import annotations

import argparse
import sys

import numpy as np


def _demo(args) -> int:
    """A short static example on a simulated gyro: white rate noise plus a rate random walk."""
    import dynavar

    rng = np.random.default_rng(args.seed)
    rate = 100.0
    n = 200_000
    N = 0.1  # deg/h * sqrt(s) ... white rate noise density in rate-unit * sqrt(s)
    K = 0.002  # rate random walk in rate-unit / sqrt(s)
    y = N * np.sqrt(rate) * rng.standard_normal(n) + np.cumsum(K / np.sqrt(rate) * rng.standard_normal(n))
    res = dynavar.oadev(y, rate=rate, taus="octave")
    ci = dynavar.confidence(res)
    print(f"dynavar {dynavar.__version__}: overlapping Allan deviation of a simulated gyro "
          f"({n} samples at {rate:g} Hz, N = {N}, K = {K})")
    print(f"{'tau [s]':>10} {'ADEV':>12} {'68% lo':>12} {'68% hi':>12} {'terms':>8} {'noise':>15} {'model':>12}")
    names = {2: "white PM", 1: "flicker PM", 0: "white FM", -1: "flicker FM", -2: "random-walk FM"}
    for t, d, lo, hi, n_, a in zip(res.taus, res.devs, ci.lo, ci.hi, res.ns, ci.alpha):
        model = np.sqrt(N**2 / t + K**2 * t / 3)
        print(f"{t:>10.3g} {d:>12.4e} {lo:>12.4e} {hi:>12.4e} {n_:>8d} {names[int(a)]:>15} {model:>12.4e}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="dynavar", description="Allan-family and dynamic variance analysis")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="run a short example and print its results")
    demo.add_argument("--seed", type=int, default=1)
    demo.add_argument("--out", default=None, help="output directory (reserved for the report)")
    demo.set_defaults(func=_demo)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("dynavar: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
