"""Streams against the batch call: throughput, memory, and the share of a core in real time.

For DAVAR and K-DTVAR on the same data and parameters, the script times the batch call
(`dynavar.davar` / `dynavar.kdtvar` on the whole array) and the stream (`push` of chunks of
`--chunk` samples, results discarded as they arrive) and prints samples per second of each and
their ratio (the goal: a stream at least half as fast as the batch call). Each side is timed
`--repeat` times, alternating, and the median of the pair ratios is printed.

Memory: in a fresh process, `--memory-n` samples (default 1e8, generated chunk by chunk) go
through a K-DTVAR stream with windows 4096..32768 in chunks of 1e5; the growth of the resident
memory (peak VmHWM less the resident size after the first chunks) is printed against the goal
of 50 MB.

    python benchmarks/stream.py
    python benchmarks/stream.py --n 2000000 --memory-n 10000000 --repeat 3
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

import numpy as np

KW = {
    "davar": dict(window=10_000, hop=100),
    "kdtvar": dict(min_window=4096, max_window=32768, threshold=3.1),
}

CHILD = r"""
import sys, numpy as np, dynavar
def kb(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1])
n, chunk = int(sys.argv[1]), 100_000
s = dynavar.KdtvarStream(1000.0, min_window=4096, max_window=32768, threshold=3.1)
rng = np.random.default_rng(0)
epochs = 0
for i in range(n // chunk):
    epochs += len(s.push(rng.standard_normal(chunk)).epochs)
    if i == 4:
        base = kb("VmRSS")
print(kb("VmHWM") - base, epochs, s.buffered)
"""


def run_stream(cls, y, chunk, kw):
    s = cls(100.0, **kw)
    e = 0
    for at in range(0, y.size, chunk):
        e += len(s.push(y[at : at + chunk]).epochs)
    return e


def main():
    import dynavar

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=10_000_000)
    ap.add_argument("--chunk", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--memory-n", type=int, default=100_000_000)
    a = ap.parse_args()
    y = np.random.default_rng(1).standard_normal(a.n)
    print(f"{a.n:.0e} samples, chunks of {a.chunk}; median of {a.repeat} alternating pairs")
    print(f"{'method':8s} {'batch Ms/s':>11s} {'stream Ms/s':>12s} {'ratio':>6s}  (goal >= 0.5)")
    for method, cls in (("davar", dynavar.DavarStream), ("kdtvar", dynavar.KdtvarStream)):
        kw = KW[method]
        batch_call = getattr(dynavar, method)
        ratios, tb, ts = [], [], []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            b = batch_call(y, 100.0, **kw)
            tb.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            e = run_stream(cls, y, a.chunk, kw)
            ts.append(time.perf_counter() - t0)
            ratios.append(tb[-1] / ts[-1])
            assert e == len(b.epochs), (e, len(b.epochs))
        r = statistics.median(ratios)
        print(f"{method:8s} {a.n / statistics.median(tb) / 1e6:11.1f} {a.n / statistics.median(ts) / 1e6:12.1f} {r:6.2f}")
        if method == "kdtvar":
            per = statistics.median(ts) / a.n
            for fs in (1.0, 100.0, 1000.0, 2000.0):
                print(f"  K-DTVAR stream at {fs:6.0f} Hz: {100 * per * fs:.4f} % of one core")
    if a.memory_n:
        out = subprocess.run([sys.executable, "-c", CHILD, str(a.memory_n)], capture_output=True, text=True, check=True)
        grow, epochs, held = out.stdout.split()
        print(f"memory: {a.memory_n:.0e} samples pushed in chunks of 1e5 (K-DTVAR 4096..32768): resident memory grew "
              f"{int(grow) / 1024:.1f} MB (goal < 50 MB); {epochs} epochs emitted and discarded; {held} samples held at the end")


if __name__ == "__main__":
    main()
