"""The ``dynavar`` command line: ``analyze``, ``simulate`` and ``demo``.

Exit status 0 on success; 2 on bad input, with one line on stderr that says what and where;
130 when interrupted. Nothing half-written is left in the output directory.
"""

from __future__ import annotations

import argparse
import pathlib
import signal
import sys
import threading
import time

import numpy as np


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        sys.stderr.write(f"dynavar: error: {message}\n")
        raise SystemExit(2)


class RunProgress:
    """One progress display for the whole run on stderr (tqdm): reading, each axis (static
    curve, dynamic surface as the core reports it, per-window fits), figures and report; drawn
    only on a terminal and without --quiet. It also keeps the time of every part (--profile)."""

    # units of work: reading 1; per axis: static 1, dynamic 6, fit 2, figures 1; tables and report 1
    def __init__(self, enabled: bool):
        from tqdm import tqdm

        self.bar = tqdm(total=1, disable=not enabled, file=sys.stderr, unit="", leave=False, mininterval=0,
                        bar_format="{desc:<32} |{bar}| {percentage:3.0f}% {elapsed}<{remaining}")
        self.t = time.perf_counter()
        self.times = []  # (label, seconds)
        self.pos = 0.0
        self.bar.set_description("reading")

    def plan(self, n_axes: int, dynamic: bool):
        self.bar.total = 1 + n_axes * (1 + (8 if dynamic else 0) + 1) + 2
        self.bar.refresh()

    def _to(self, pos: float, desc: str | None = None):
        if desc:
            self.bar.set_description(desc, refresh=False)
        self.bar.update(max(0.0, pos - self.pos))
        self.pos = max(pos, self.pos)

    def step(self, label: str, units: float, desc: str | None = None):
        """A part ended: its time is recorded, the bar moves on by its units."""
        now = time.perf_counter()
        self.times.append((label, now - self.t))
        self.t = now
        self._to(self.pos + units, desc)

    def core(self, base: float, span: float, desc: str):
        """A progress(done, total) callback for a core call spanning `span` units from `base`."""
        def cb(done, total):
            self._to(base + span * (done / total if total else 1.0), desc)
        return cb

    def close(self):
        self.bar.close()

    def profile(self) -> str:
        total = sum(t for _, t in self.times)
        rows = [f"{label:<40} {t:8.3f} s {100 * t / total:5.1f} %" for label, t in self.times]
        return "\n".join(["dynavar: profile (wall time of each part)"] + rows + [f"{'total':<40} {total:8.3f} s"])


def _analyze(args) -> int:
    from . import outdir
    from .analysis import Options, analyze_axis, check_options, resolve_axes, write_outputs
    from .io import read

    rec = read(args.file, time_column=args.time_column, topic=args.topic, time_unit=args.time_unit, ignore_time=args.ignore_time)
    cols = rec.columns
    if args.column:
        names = list(cols)
        pick = []
        for c in args.column:
            if c in rec.text_columns:
                raise _InputError(f"{args.file}: column {c!r} holds text, not samples")
            if c in cols:
                pick.append(c)
            elif c.isdigit() and 1 <= int(c) <= len(names):
                pick.append(names[int(c) - 1])
            else:
                raise _InputError(f"{args.file}: no column {c!r}; columns are {names}")
        cols = {c: cols[c] for c in pick}
    else:
        cols = {c: cols[c] for c in rec.default_columns}
    rate, sampling = _rate(args, rec)
    threshold = args.threshold
    if threshold != "auto":
        try:
            threshold = float(threshold)
        except ValueError:
            raise _InputError(f"--threshold={args.threshold!r} must be a number or 'auto'") from None
    opts = Options(rate=rate, columns=list(cols), data_type=args.data_type, units=args.units, method=args.method,
                   window=args.window, min_window=args.min_window, max_window=args.max_window,
                   window_step=args.window_step, threshold=threshold, hop=args.hop)
    check_options(opts, rec.n)
    results = []
    skipped = []
    live = []
    for name, y in cols.items():
        finite = y[np.isfinite(y)]
        if finite.size < 32 or np.ptp(finite) == 0:
            skipped.append(name)
        else:
            live.append(name)
    if not live:
        raise _InputError(f"{args.file}: every column is constant or has fewer than 32 finite samples ({', '.join(skipped)})")
    axes = resolve_axes(rec, live, args.units, args.data_type)  # every unit known before any work
    out = outdir.check(args.out or "dynavar-out")  # and the output directory
    run = args.run_progress
    run.plan(len(axes), args.method != "static")
    run.step("read " + pathlib.Path(args.file).name, 1, f"{axes[0].name}: static")
    for ax in axes:
        base = run.pos + 1
        units = {"static": 1, "dynamic": 6, "fit": 2}
        desc = {"static": f"{ax.name}: {args.method}", "dynamic": f"{ax.name}: per-window fits", "fit": f"{ax.name}: done"}
        results.append(analyze_axis(ax, cols[ax.name], rate, opts, progress=run.core(base, 6, f"{ax.name}: {args.method}"),
                                    step=lambda label, ax=ax: run.step(f"{ax.name}: {label}", units[label] if label != "dynamic" else 0,
                                                                       desc[label])))
    for name in skipped:
        sys.stderr.write(f"dynavar: note: column {name!r} is constant (a dead axis?) or nearly empty; skipped\n")
    rec.notes.extend(f"column {n!r} skipped: constant or fewer than 32 finite samples" for n in skipped)
    summary = write_outputs(results, rec, rate, opts, out, sampling=sampling,
                            step=lambda label: run.step(label, 1, "figures" if label.startswith("figures") else "report"))
    run.close()
    if args.profile:
        sys.stderr.write(run.profile() + "\n")
    for w in summary["notes"]:
        if "not resolved" in w:
            sys.stderr.write(f"dynavar: warning: {w}\n")
    if not args.quiet:
        print(f"dynavar: analysed {len(results)} axis(es) of {rec.n} samples at {rate:g} Hz; wrote {len(summary['files'])} files to {out}/")
        for a in results:
            f = a.fit
            print(f"  {a.name} ({a.axis.sensor or a.units}): N = {f.N:.4g} {f.units['N']}, B = {f.B:.4g} {f.units['B']}, "
                  f"K = {f.K:.4g} {f.units['K']}; {a.verdict}")
    return 0


RATE_TOLERANCE = 1e-3  # --rate may differ from the time column's rate by this much


def _rate(args, rec):
    """The sampling rate and summary.json's ``sampling`` entry: from the time column (checked
    against --rate when both are given) or from --rate."""
    if args.rate is not None and not (np.isfinite(args.rate) and args.rate > 0):
        raise _InputError(f"--rate={args.rate:g} must be a finite number > 0 (Hz)")
    if rec.rate is not None:
        if args.rate is not None and abs(args.rate / rec.rate - 1.0) > RATE_TOLERANCE:
            raise _InputError(
                f"{args.file}: --rate {args.rate:g} disagrees with the {rec.sampling['rate_source']} ({rec.rate:.6g} Hz); "
                "leave --rate out, or pass --ignore-time to take the rows as samples at --rate"
            )
        return rec.rate, dict(rec.sampling)
    if args.rate is None:
        raise _InputError(f"{args.file}: no time column to infer the sampling rate from; give --rate HZ")
    return args.rate, {"rate_hz": args.rate, "rate_source": "--rate", "missing": 0, "max_jitter_s": None}


def _simulate(args) -> int:
    from . import simulate
    from .io import write_csv

    if args.scenario == "paper-step":
        sim = simulate.paper_step(seed=args.seed)
    elif args.scenario == "fog-startup":
        sim = simulate.fog_startup(seed=args.seed)
    else:
        sim = simulate.gyro(args.n, args.rate, Q=args.Q, N=args.N, B=args.B, K=args.K, R=args.R, units=args.units, seed=args.seed)
    from .units import column_suffix

    out = pathlib.Path(args.out)
    t = np.arange(len(sim.data)) / sim.rate
    tmp = out.with_name(out.name + ".part")
    # the column states its unit, so that analyze reads it back
    write_csv(tmp, {"time_s": t, f"rate_{column_suffix(sim.units)}": sim.data})
    tmp.replace(out)
    print(f"dynavar: wrote {len(sim.data)} samples at {sim.rate:g} Hz to {out}")
    return 0


def _demo(args) -> int:
    """The paper's scenarios, K-DTVAR against DAVAR, in one report."""
    from .demo import run

    run(args.out, seed=args.seed)
    return 0


class _InputError(Exception):
    pass


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="dynavar", description="Allan-family and dynamic (K-DTVAR) variance analysis of gyros and clocks")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    a = sub.add_parser("analyze", help="analyse a recording and write a report")
    a.add_argument("file", help="CSV/TSV/whitespace text (.gz ok), .npy, .parquet, or a ROS bag")
    a.add_argument("--rate", type=float, help="sampling rate in Hz (default: from a time column)")
    a.add_argument("--column", action="append", help="axis column name or 1-based number (repeatable; default: all)")
    a.add_argument("--time-column", help="name of the time column (default: t, time, timestamp, ...)")
    a.add_argument("--topic", help="ROS bag topic (default: the first sensor_msgs/Imu)")
    a.add_argument("--time-unit", choices=["s", "ms", "us", "ns"], help="unit of the time column when its name does not say")
    a.add_argument("--ignore-time", action="store_true", help="ignore the time column: rows are samples at --rate")
    a.add_argument("--data-type", choices=["rate", "angle"], help="rate or angle samples (default: from the unit)")
    a.add_argument("--units", help="unit of the samples: deg/s (dps), deg/h, rad/s, m/s^2, g; deg, rad for angles; 1 "
                                   "(default: from the format or the column name; never assumed)")
    a.add_argument("--method", choices=["kdtvar", "davar", "static"], default="kdtvar")
    a.add_argument("--window", type=int, help="DAVAR window in samples")
    a.add_argument("--min-window", type=int)
    a.add_argument("--max-window", type=int)
    a.add_argument("--window-step", type=float)
    a.add_argument("--threshold", default="auto", help="kurtosis threshold k, or 'auto'")
    a.add_argument("--hop", type=int)
    a.add_argument("--out", help="output directory (default: dynavar-out)")
    a.add_argument("--quiet", action="store_true", help="no progress bar, no summary lines")
    a.add_argument("--profile", action="store_true", help="print where the time went (read, per axis, figures, report)")
    a.set_defaults(func=_analyze)
    s = sub.add_parser("simulate", help="write a simulated record as CSV")
    s.add_argument("scenario", choices=["paper-step", "fog-startup", "gyro"])
    s.add_argument("--out", required=True)
    s.add_argument("--seed", type=int)
    s.add_argument("--n", type=int, default=100_000)
    s.add_argument("--rate", type=float, default=100.0)
    s.add_argument("--units", default="deg/h", help="unit of the simulated samples (deg/h, deg/s, rad/s, m/s^2, g, 1)")
    for k in "QNBKR":
        s.add_argument(f"--{k}", type=float, default=0.0)
    s.set_defaults(func=_simulate)
    d = sub.add_parser("demo", help="the paper's scenarios: K-DTVAR against DAVAR, in one report")
    d.add_argument("--seed", type=int, default=1)
    d.add_argument("--out", default="dynavar-demo", help="output directory (default: dynavar-demo)")
    d.set_defaults(func=_demo)
    return p


def main(argv=None) -> int:
    from .errors import DynavarError

    args = build_parser().parse_args(argv)
    if args.command == "analyze":
        args.run_progress = RunProgress((not args.quiet) and sys.stderr.isatty())
    previous = signal.signal(signal.SIGTERM, _terminate) if threading.current_thread() is threading.main_thread() else None
    try:
        return args.func(args)
    except KeyboardInterrupt:
        sys.stderr.write("\ndynavar: interrupted; nothing was written\n")
        return 130
    except _Terminated:
        sys.stderr.write("\ndynavar: terminated; nothing was written\n")
        return 143
    except (DynavarError, _InputError, ValueError, OSError) as exc:
        msg = " ".join(str(exc).split())
        sys.stderr.write(f"dynavar: error: {msg}\n")
        return 2
    finally:
        if getattr(args, "run_progress", None) is not None:
            args.run_progress.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every cleanup runs (no half-written output)."""


def _terminate(signum, frame):
    raise _Terminated()


if __name__ == "__main__":
    sys.exit(main())
