"""Reading the files users have: delimited text (optionally gzip-compressed), ``.npy``, Parquet and
the ``sensor_msgs/Imu`` topics of ROS 1 / ROS 2 bags.

Every reader returns a :class:`Record` (one numeric array per axis, and the sampling rate when
the file carries time stamps). Problems raise :class:`FileFormatError` (a ``ValueError``) whose
message names the file and, for text, the line and column.
"""

from __future__ import annotations

import gzip
import io
import pathlib
import re
from dataclasses import dataclass, field

import numpy as np

from .errors import DynavarError

TIME_NAMES = {"t", "time", "timestamp", "time_s", "times", "sec", "secs", "seconds", "stamp", "t_s"}
UNIFORM_TOLERANCE = 0.01  # largest allowed |dt - median(dt)| / median(dt)


class FileFormatError(DynavarError):
    """A file that cannot be read as samples; the message says what and where."""


@dataclass
class Record:
    """Samples read from a file.

    Attributes
    ----------
    columns : dict of str -> ndarray
        One 1-D float array per axis, in file order.
    rate : float or None
        Sampling rate in Hz inferred from a time column or time stamps, else None.
    source : str
        The file it came from.
    """

    columns: dict
    rate: float | None
    source: str
    notes: list = field(default_factory=list)

    @property
    def n(self) -> int:
        return len(next(iter(self.columns.values())))


def _fail(path, msg, line=None, col=None):
    where = str(path)
    if line is not None:
        where += f", line {line}"
    if col is not None:
        where += f", column {col}"
    raise FileFormatError(f"{where}: {msg}")


def rate_from_times(t, path, what="time column") -> float:
    """Sampling rate from time stamps (seconds), checking that the sampling is uniform."""
    t = np.asarray(t, dtype=float)
    if len(t) < 3:
        _fail(path, f"{what} has fewer than 3 samples, cannot infer the rate")
    dt = np.diff(t)
    if not np.all(np.isfinite(dt)):
        _fail(path, f"{what} holds non-finite values")
    med = float(np.median(dt))
    if med <= 0:
        _fail(path, f"{what} is not increasing (median step {med:g} s)")
    dev = np.abs(dt - med) / med
    off = np.nonzero(dev > UNIFORM_TOLERANCE)[0]
    if off.size:
        k = int(off[0])
        _fail(
            path,
            f"{what} is not uniformly sampled: step {k + 1} (sample {k} to {k + 1}) is {dt[k]:.6g} s against a "
            f"median of {med:.6g} s ({100 * dev[k]:.1f} % off, {off.size} irregular steps in all); "
            "resample the record or pass a uniformly sampled file",
        )
    return 1.0 / med


def _open_text(path: pathlib.Path) -> str:
    raw = path.read_bytes()
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError) as exc:
            _fail(path, f"is a damaged gzip file ({exc})")
    if b"\x00" in raw[:65536]:
        _fail(path, "is a binary file, not text (expected CSV/TSV/whitespace columns, .npy, .parquet or a ROS bag)")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        _fail(path, f"is not UTF-8 text (byte {exc.start})")


_SPLIT_WS = re.compile(r"[ \t]+")


def read_text(path, time_column=None) -> Record:
    """Delimited text: comma, semicolon, tab or whitespace separated; ``#`` starts a comment;
    an optional header line of names; a time column (by name, or `time_column`) gives the rate."""
    path = pathlib.Path(path)
    text = _open_text(path)
    lines = text.splitlines()
    body = []
    for no, line in enumerate(lines, start=1):
        s = line.split("#", 1)[0].strip()
        if s:
            body.append((no, s))
    if not body:
        _fail(path, "holds no data (empty, or only comments)")
    first = body[0][1]
    delim = None
    for d in (",", ";", "\t"):
        if d in first:
            delim = d
            break

    def split(s):
        return [c.strip() for c in (s.split(delim) if delim else _SPLIT_WS.split(s))]

    head = split(first)

    def is_number(tok):
        try:
            float(tok)
            return True
        except ValueError:
            return False

    names = None
    if not all(is_number(c) for c in head):
        names = [c if c else f"col{i + 1}" for i, c in enumerate(head)]
        rows = body[1:]
        if not rows:
            _fail(path, "has a header but no data rows", line=body[0][0])
    else:
        rows = body
    ncol = len(names) if names else len(head)
    if names is None:
        names = [f"col{i + 1}" for i in range(ncol)]
    if len(set(names)) != len(names):
        _fail(path, f"header repeats a column name: {names}", line=body[0][0])
    # fast path: all rows in one go; an empty cell is a missing sample (NaN)
    flat = []
    for no, s in rows:
        cells = [c if c else "nan" for c in split(s)]
        if len(cells) != ncol:
            _fail(path, f"has {len(cells)} fields where the {'header' if names else 'first row'} has {ncol} (ragged rows)", line=no)
        flat.append(cells)
    try:
        data = np.array(flat, dtype=float)
    except ValueError:
        for no, s in rows:
            for j, c in enumerate(split(s), start=1):
                if c and not is_number(c):
                    _fail(path, f"non-numeric value {c!r} in column {names[j - 1]!r}", line=no, col=j)
        raise
    bad = ~np.isfinite(data) & ~np.isnan(data)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        _fail(path, f"infinite value in column {names[j]!r}", line=rows[i][0], col=j + 1)
    cols = {n: np.ascontiguousarray(data[:, j]) for j, n in enumerate(names)}
    rate = None
    tname = None
    if time_column is not None:
        if time_column not in cols:
            _fail(path, f"no time column {time_column!r}; columns are {list(cols)}")
        tname = time_column
    else:
        for n in names:
            if n.lower() in TIME_NAMES:
                tname = n
                break
    notes = []
    if tname is not None:
        rate = rate_from_times(cols.pop(tname), path, f"time column {tname!r}")
        notes.append(f"rate {rate:.6g} Hz inferred from column {tname!r}")
    if not cols:
        _fail(path, "holds only a time column, no samples")
    return Record(cols, rate, str(path), notes)


def read_npy(path) -> Record:
    path = pathlib.Path(path)
    try:
        arr = np.load(path, allow_pickle=False)
    except Exception as exc:  # a damaged header raises SyntaxError, TokenError, ... from numpy's parser
        _fail(path, f"is not a readable .npy array ({type(exc).__name__}: {exc})")
    if arr.dtype.kind not in "fiu":
        _fail(path, f"holds {arr.dtype} values, not numbers")
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        _fail(path, f"must be 1-D (one axis) or 2-D (samples x axes), got shape {arr.shape}")
    if arr.size == 0:
        _fail(path, f"holds no samples (shape {arr.shape})")
    arr = arr.astype(float)
    if np.isinf(arr).any():
        i, j = np.argwhere(np.isinf(arr))[0]
        _fail(path, f"infinite value at sample {i}, axis {j}")
    return Record({f"col{j + 1}": np.ascontiguousarray(arr[:, j]) for j in range(arr.shape[1])}, None, str(path))


def read_parquet(path, time_column=None) -> Record:
    path = pathlib.Path(path)
    try:
        import pyarrow.parquet as pq
    except ImportError:
        _fail(path, "reading Parquet needs pyarrow: pip install pyarrow")
    try:
        table = pq.read_table(path)
    except Exception as exc:  # pyarrow raises several types
        _fail(path, f"is not a readable Parquet file ({exc})")
    if table.num_rows == 0:
        _fail(path, f"holds no rows (columns {table.column_names})")
    cols = {}
    for name in table.column_names:
        col = table.column(name)
        try:
            cols[name] = np.asarray(col.to_numpy(zero_copy_only=False), dtype=float)
        except (TypeError, ValueError):
            continue  # a non-numeric column (label, string time) is not an axis
    if not cols:
        _fail(path, "has no numeric column")
    tname = time_column if time_column is not None else next((n for n in cols if n.lower() in TIME_NAMES), None)
    rate = None
    if tname is not None:
        if tname not in cols:
            _fail(path, f"no time column {tname!r}; columns are {list(cols)}")
        rate = rate_from_times(cols.pop(tname), path, f"time column {tname!r}")
        if not cols:
            _fail(path, f"holds only the time column {tname!r}, no samples")
    for name, v in cols.items():
        if np.isinf(v).any():
            _fail(path, f"infinite value in column {name!r} at row {int(np.argmax(np.isinf(v)))}")
    return Record(cols, rate, str(path))


def read_bag(path, topic=None) -> Record:
    """The angular velocity (rad/s) of a ``sensor_msgs/Imu`` topic of a ROS 1 (``.bag``) or
    ROS 2 (directory or ``.db3``/``.mcap``) bag, through the pure-Python `rosbags` library."""
    path = pathlib.Path(path)
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        _fail(path, "reading ROS bags needs rosbags: pip install rosbags")
    target = path.parent if path.suffix in (".db3", ".mcap") else path
    try:
        with AnyReader([target]) as reader:
            imus = [c for c in reader.connections if c.msgtype == "sensor_msgs/msg/Imu"]
            if topic is not None:
                imus = [c for c in imus if c.topic == topic]
            if not imus:
                have = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
                _fail(path, f"has no sensor_msgs/Imu topic{' ' + repr(topic) if topic else ''}; topics: {have}")
            conn = imus[0]
            t, w = [], []
            for c, _, raw in reader.messages(connections=[conn]):
                msg = reader.deserialize(raw, c.msgtype)
                t.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
                av = msg.angular_velocity
                w.append((av.x, av.y, av.z))
    except FileFormatError:
        raise
    except Exception as exc:
        _fail(path, f"is not a readable ROS bag ({type(exc).__name__}: {exc})")
    if len(w) < 3:
        _fail(path, f"topic {conn.topic!r} has only {len(w)} messages")
    w = np.asarray(w, dtype=float)
    rate = rate_from_times(np.asarray(t), path, f"header stamps of {conn.topic!r}")
    return Record({"wx_rad_s": w[:, 0].copy(), "wy_rad_s": w[:, 1].copy(), "wz_rad_s": w[:, 2].copy()}, rate, str(path),
                  [f"topic {conn.topic}, rate {rate:.6g} Hz from header stamps"])


def read(path, *, time_column=None, topic=None) -> Record:
    """Read `path` by its kind (extension, magic bytes)."""
    path = pathlib.Path(path)
    if not path.exists():
        _fail(path, "no such file or directory")
    if path.is_dir():
        if (path / "metadata.yaml").exists():
            return read_bag(path, topic)
        _fail(path, "is a directory (a ROS 2 bag directory needs its metadata.yaml)")
    if path.stat().st_size == 0:
        _fail(path, "is empty")
    with path.open("rb") as fh:
        head = fh.read(16)
    if head.startswith(b"\x93NUMPY") or path.suffix.lower() == ".npy":
        return read_npy(path)
    if head.startswith(b"PAR1") or path.suffix.lower() in (".parquet", ".pq"):
        return read_parquet(path, time_column)
    if head.startswith(b"#ROSBAG") or path.suffix.lower() in (".bag", ".db3", ".mcap"):
        return read_bag(path, topic)
    return read_text(path, time_column)


def write_csv(path, columns: dict, header=True):
    """Write columns as CSV (used by ``dynavar simulate``)."""
    names = list(columns)
    arr = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    buf = io.StringIO()
    np.savetxt(buf, arr, delimiter=",", header=",".join(names) if header else "", comments="", fmt="%.10g")
    pathlib.Path(path).write_text(buf.getvalue())


__all__ = ["Record", "FileFormatError", "read", "read_text", "read_npy", "read_parquet", "read_bag", "rate_from_times", "write_csv"]
