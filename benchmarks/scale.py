"""One record beyond memory: octave OADEV and DAVAR on a memory-mapped .npy file.

The script writes (once, chunk by chunk) a record of `--n` samples (default 2e9: 16 GB) as
`--path`, then in a fresh process per case runs on `np.load(path, mmap_mode="r")`:

* octave OADEV (the block-sum engine), and
* DAVAR (OADEV in windows of `--window` samples every `--hop`),

printing the wall time, the throughput and the peak *anonymous* resident memory (RssAnon sampled
every 2 ms: the record's pages are the file's, in the page cache, which is not anonymous
memory). The same two cases on an in-memory record of `--n-memory` samples (default 1e8) give the
in-memory throughput; the ratio memory-mapped / in-memory is the figure to compare with 0.7.

    python benchmarks/scale.py                        # 2e9 samples, 16 GB on disk
    python benchmarks/scale.py --n 300000000 --keep   # smaller; keep the file for a rerun
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np

CHILD = r"""
import sys, threading, time, numpy as np, dynavar
path, n_mem, case, window, hop = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
def anon():
    for line in open("/proc/self/status"):
        if line.startswith("RssAnon"):
            return int(line.split()[1]) / 1024
if n_mem:
    y = 3.0 + np.random.default_rng(1).standard_normal(n_mem)
else:
    y = np.load(path, mmap_mode="r")
base, peak, stop = anon(), [0.0], []
def watch():
    while not stop:
        peak[0] = max(peak[0], anon()); time.sleep(0.002)
t = threading.Thread(target=watch); t.start()
t0 = time.perf_counter()
if case == "oadev":
    r = dynavar.oadev(y, 100.0, taus="octave")
else:
    r = dynavar.davar(y, 100.0, window=window, hop=hop)
dt = time.perf_counter() - t0
stop.append(1); t.join()
print(y.size, dt, peak[0] - base, base)
"""


def write(path, n):
    chunk = 1 << 24
    mm = np.lib.format.open_memmap(path, mode="w+", dtype=np.float64, shape=(n,))
    rng = np.random.default_rng(0)
    for a in range(0, n, chunk):
        k = min(chunk, n - a)
        mm[a : a + k] = 3.0 + rng.standard_normal(k)
    mm.flush()
    del mm


def run(path, n_mem, case, window, hop):
    out = subprocess.run([sys.executable, "-c", CHILD, path, str(n_mem), case, str(window), str(hop)], capture_output=True, text=True, check=True)
    n, dt, peak, base = out.stdout.split()
    return int(n), float(dt), float(peak), float(base)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=float, default=2e9)
    ap.add_argument("--n-memory", type=float, default=1e8)
    ap.add_argument("--path", default=os.path.join(os.environ.get("DYNAVAR_TMPDIR") or tempfile.gettempdir(), "dynavar-scale.npy"))
    ap.add_argument("--window", type=int, default=100_000)
    ap.add_argument("--hop", type=int, default=10_000)
    ap.add_argument("--keep", action="store_true", help="keep the record file")
    a = ap.parse_args()
    n = int(a.n)
    have = os.path.exists(a.path) and np.load(a.path, mmap_mode="r").shape == (n,)
    if not have:
        print(f"writing {n:.2g} samples ({8 * n / 1e9:.1f} GB) to {a.path} ...", flush=True)
        write(a.path, n)
    try:
        print(f"{'case':8s} {'record':>22s} {'time':>8s} {'Ms/s':>7s} {'anonymous peak':>15s}")
        rows = {}
        for case in ("oadev", "davar"):
            for label, n_mem in (("memory-mapped", 0), ("in memory", int(a.n_memory))):
                size, dt, peak, base = run(a.path, n_mem, case, a.window, a.hop)
                rows[(case, label)] = size / dt
                print(f"{case:8s} {label + f' {size:.1e}':>22s} {dt:7.1f}s {size / dt / 1e6:7.1f} {peak:11.0f} MB"
                      + (f"  (+ the {8 * size / 1e9:.1f} GB record)" if n_mem else ""), flush=True)
            print(f"{case:8s} memory-mapped / in-memory throughput: {rows[(case, 'memory-mapped')] / rows[(case, 'in memory')]:.2f} (goal >= 0.7)")
    finally:
        if not a.keep:
            os.unlink(a.path)


if __name__ == "__main__":
    main()
