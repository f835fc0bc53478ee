"""The whole analysis run: ``dynavar analyze`` against the plain baseline, side by side.

The baseline is what a user would do by hand: ``pandas.read_csv`` of the file and one
``allantools.oadev`` (octave taus) per axis. Each side runs in a fresh subprocess, so that its
peak memory can be read from the kernel (VmHWM), and each is timed as the best of `--repeat`
runs, the two sides alternating. Printed: the best times, the ratio dynavar/baseline (the median
over the pairs of runs; issue target: at most 4), dynavar's peak
memory in units of the data array (target: at most 10), and dynavar's own ``--profile``.

    python benchmarks/analyze.py                       # the ADIS16405 file of ../shared/data
    python benchmarks/analyze.py --file imu.csv --rate 100 --units deg/s --repeat 3
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
DEFAULT = HERE.parent.parent / "shared" / "data" / "adis16405_static_gyro_100hz.csv.gz"

BASELINE = r"""
import json, sys, time
t0 = time.perf_counter()
import pandas as pd, allantools
d = pd.read_csv(sys.argv[1])
for c in d.columns:
    allantools.oadev(d[c].to_numpy(), rate=float(sys.argv[2]), data_type="freq", taus="octave")
t = time.perf_counter() - t0
hwm = next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmHWM"))
print(json.dumps({"seconds": t, "peak": hwm, "data_bytes": int(d.to_numpy(dtype=float).nbytes)}))
"""

DYNAVAR = r"""
import json, sys, time, io, contextlib
t0 = time.perf_counter()
from dynavar.cli import main
err = io.StringIO()
with contextlib.redirect_stderr(err):
    code = main(sys.argv[1:])
t = time.perf_counter() - t0
hwm = next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmHWM"))
print(json.dumps({"seconds": t, "peak": hwm, "code": code, "stderr": err.getvalue()}))
"""


def child(code: str, args: list) -> dict:
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--file", default=str(DEFAULT))
    p.add_argument("--rate", default="100")
    p.add_argument("--units", default=None, help="passed to analyze when the file does not state its units")
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args()
    if not pathlib.Path(a.file).exists():
        print(f"no file {a.file} (the ADIS file lives in ../shared/data)")
        return 1
    # the two sides alternate, so that a change of the machine's load hits both alike; the ratio
    # is the median of the pairs' ratios
    bases, runs = [], []
    with tempfile.TemporaryDirectory() as d:
        for i in range(a.repeat):
            bases.append(child(BASELINE, [a.file, a.rate]))
            argv = ["analyze", a.file, "--rate", a.rate, "--out", f"{d}/out{i}", "--quiet", "--profile"]
            if a.units:
                argv += ["--units", a.units]
            r = child(DYNAVAR, argv)
            if r["code"] != 0:
                print(r["stderr"])
                return 1
            runs.append(r)
    base = min(bases, key=lambda r: r["seconds"])
    best = min(runs, key=lambda r: r["seconds"])
    ratios = sorted(r["seconds"] / b["seconds"] for r, b in zip(runs, bases))
    median_ratio = ratios[len(ratios) // 2] if len(ratios) % 2 else 0.5 * (ratios[len(ratios) // 2 - 1] + ratios[len(ratios) // 2])
    data = base["data_bytes"]
    print(f"file: {a.file} ({data / 1e6:.1f} MB of samples as float64)")
    print(f"{'':<28}{'seconds':>10}{'peak MB':>10}{'peak / data':>13}")
    print(f"{'pandas + allantools.oadev':<28}{base['seconds']:>10.2f}{base['peak'] / 1e6:>10.0f}{base['peak'] / data:>13.1f}")
    print(f"{'dynavar analyze':<28}{best['seconds']:>10.2f}{best['peak'] / 1e6:>10.0f}{best['peak'] / data:>13.1f}")
    print(f"time ratio dynavar / baseline: {median_ratio:.1f} (median of {len(ratios)} pairs, {ratios[0]:.1f} to {ratios[-1]:.1f}; "
          f"best against best {best['seconds'] / base['seconds']:.1f}; target <= 4)")
    print(f"dynavar peak memory / data array: {best['peak'] / data:.1f} (target <= 10)")
    prof = best["stderr"].split("dynavar: profile")[-1]
    print("dynavar profile" + prof)
    return 0


if __name__ == "__main__":
    sys.exit(main())
