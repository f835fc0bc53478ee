"""Reading the files users have: delimited text (optionally gzip-compressed), ``.npy``, Parquet and
the ``sensor_msgs/Imu`` topics of ROS 1 / ROS 2 bags.

Every reader returns a :class:`Record`: one float array per axis on a uniform time grid, the
sampling rate when the file carries time stamps, and the units that the format defines or the
column names state (never a guessed one). Problems raise :class:`FileFormatError` (a
``ValueError``) whose message names the file and, for text, the line and column.

| format | how it is recognised | time | units |
|---|---|---|---|
| CSV, ``;`` with decimal commas, TSV, whitespace (``.gz`` too) | content | a column named ``t``, ``time``, ``timestamp``, ... | from the names: ``gx_dps``, ``w [rad s^-1]``, ``ax_mps2`` |
| EuRoC / Kalibr CSV | ``#timestamp [ns],w_RS_S_x [rad s^-1],...`` (the ``#`` line is the header) | ``timestamp`` in ns | rad/s, m/s^2 (the format's) |
| ``rostopic echo -p`` CSV | ``%time,field.header.seq,...`` | ``field.header.stamp`` (ns) | ``field.angular_velocity.*`` rad/s, ``field.linear_acceleration.*`` m/s^2 |
| ``.npy`` | magic bytes, extension | none | none |
| Parquet | magic bytes, extension | a time-named column, or an Arrow/pandas datetime column | from the names |
| ROS 1 / ROS 2 bag | magic bytes, extension, ``metadata.yaml`` | header stamps | rad/s, m/s^2 (``sensor_msgs/Imu``) |

Time columns may be in s, ms, us or ns, integers or floats, or datetimes; the unit comes from
the name (``[ns]``, ``_ms``), else from the values (:func:`clock_seconds`). Stamps are put on
their uniform grid (:func:`regrid`): jitter up to a quarter interval is absorbed, a missing
sample becomes NaN, repeated or backward stamps are an error naming the row.
"""

from __future__ import annotations

import csv
import gzip
import io
import pathlib
import re
from dataclasses import dataclass, field

import numpy as np

from .errors import DynavarError, InvalidArgumentError
from .units import TIME_UNITS, time_unit_from_name, unit_from_name

TIME_NAMES = {"t", "time", "timestamp", "time_s", "times", "sec", "secs", "seconds", "stamp", "t_s", "timestamps"}
ROS_TIME_NAMES = {"%time", "field.header.stamp"}
ROS_TIME_NAMES_EXTRA = {"%time", "field.header.seq"}
MAX_MISSING = 0.2  # largest share of grid points without a sample


class FileFormatError(DynavarError):
    """A file that cannot be read as samples; the message says what and where."""


@dataclass
class Record:
    """Samples read from a file, on a uniform time grid.

    Attributes
    ----------
    columns : dict of str -> ndarray
        One 1-D float array per numeric column (time excluded), in file order; NaN marks a
        missing sample (an empty cell, or a grid point where a time stamp is missing).
    rate : float or None
        Sampling rate in Hz from the time column or the stamps, else None.
    source : str
        The file it came from.
    notes : list of str
        What the reader decided (time unit, skipped text columns, missing samples, ...).
    units : dict of str -> str
        The unit each column states (its name or header annotation) or the format defines;
        columns without one are absent.
    defined_by_format : bool
        The units are the format's own definition (``sensor_msgs/Imu`` in a bag or a
        ``rostopic echo -p`` CSV, EuRoC): a different unit given by the user is a contradiction.
    default_columns : list of str
        The sensor axes to analyse when none are chosen.
    text_columns : list of str
        Columns of text (labels, frame ids), not samples.
    sampling : dict or None
        ``rate_hz``, ``rate_source``, ``missing`` (grid points with no sample), ``max_jitter_s``
        (largest distance of a stamp from its grid point), when a time column gave the rate.
    topic : str or None
        The ROS topic (bags and rostopic CSV).
    format : str
        "csv", "text", "euroc", "rostopic", "npy", "parquet" or "bag".
    """

    columns: dict
    rate: float | None
    source: str
    notes: list = field(default_factory=list)
    units: dict = field(default_factory=dict)
    defined_by_format: bool = False
    default_columns: list = field(default_factory=list)
    text_columns: list = field(default_factory=list)
    sampling: dict | None = None
    topic: str | None = None
    format: str = "csv"

    def __post_init__(self):
        self._n = len(next(iter(self.columns.values()))) if self.columns else 0

    @property
    def n(self) -> int:
        """Samples per column (kept when the columns are released after the analysis)."""
        return self._n


def _fail(path, msg, line=None, col=None):
    where = str(path)
    if line is not None:
        where += f", line {line}"
    if col is not None:
        where += f", column {col}"
    raise FileFormatError(f"{where}: {msg}")


# --- clocks ---------------------------------------------------------------------------------------


def _base_name(name: str) -> str:
    """A column name without its unit annotation or time-unit suffix ("timestamp [ns]" -> "timestamp")."""
    low = re.sub(r"[\[(][^\])]*[\])]", "", name).strip().lower().lstrip("#").strip()
    for suf in ("_ns", "_us", "_ms", "_s", "_sec"):
        if low.endswith(suf) and low[: -len(suf)] in TIME_NAMES:
            return low[: -len(suf)]
    return low


def is_time_name(name: str) -> bool:
    return _base_name(name) in TIME_NAMES or name.strip().lower() in ROS_TIME_NAMES


def clock_seconds(name: str, values, path, time_unit=None):
    """Time stamps as float seconds since the first stamp, and how their unit was decided.

    The unit comes from `time_unit`, else from the column's name or annotation (``[ns]``,
    ``_ms``, ``time_s``, ROS stamps in ns), else from the values: datetimes carry their own; whole
    numbers of the size of a present-day epoch time in ns, us, ms or s are read in that unit,
    fractional numbers as seconds when their step lies between 1 ms and 1 s (1 Hz to 1 kHz; read
    as milliseconds the same steps would mean 1 kHz to 1 MHz); other whole numbers, and fractional
    steps outside that range (a step of 10.02 is 10 ms as often as 10 s), are refused with the
    option that settles it.
    """
    v = np.asarray(values)
    if v.dtype.kind == "M":
        ns = v.astype("datetime64[ns]").astype(np.int64)
        if (v != v).any():  # NaT
            _fail(path, f"time column {name!r} has a missing (NaT) time stamp at row {int(np.flatnonzero(v != v)[0]) + 1}")
        return (ns - ns[0]).astype(np.float64) * 1e-9, "datetime"
    if v.dtype.kind not in "iuf":
        _fail(path, f"time column {name!r} does not hold numbers or datetimes (dtype {v.dtype})")
    if v.dtype.kind == "f" and not np.all(np.isfinite(v)):
        i = int(np.flatnonzero(~np.isfinite(v))[0])
        _fail(path, f"time column {name!r} has a missing or non-finite time stamp at row {i + 1}")
    unit, how = None, ""
    if time_unit is not None:
        if time_unit not in TIME_UNITS:
            raise InvalidArgumentError(f"time_unit={time_unit!r} is not one of {', '.join(map(repr, TIME_UNITS))}")
        unit, how = time_unit, "as given"
    elif name.strip().lower() in ROS_TIME_NAMES:
        unit, how = "ns", "ROS stamps"
    elif time_unit_from_name(name):
        unit, how = time_unit_from_name(name), "from the column name"
    else:
        whole = v.dtype.kind in "iu" or bool(np.all(v == np.round(v)))
        big = float(np.max(np.abs(v))) if v.size else 0.0
        for limit, u in ((1e17, "ns"), (1e14, "us"), (1e11, "ms")):
            if big >= limit:
                unit, how = u, f"from the values (epoch time in {u})"
                break
        if unit is None:
            if whole and not (1e8 <= big < 1e11):
                _fail(path, f"time column {name!r} holds whole numbers without a unit (s, ms, us or ns?); "
                            "name it with its unit (time_ms, 'time [ns]') or pass the unit (--time-unit / time_unit=)")
            if not whole:
                # fractional values: seconds, unless the step could as well be milliseconds (a
                # step of 1 or more: 1 Hz in s or 1 kHz in ms) or microseconds (a step below 1 ms)
                step = float(np.median(np.diff(v))) if v.size > 1 else 0.0
                if not (1e-3 <= step < 1.0):
                    _fail(path, f"time column {name!r} has no unit and its step of {step:.6g} could be seconds or milliseconds; "
                                "name it with its unit (time_s, time_ms, 'time [ns]') or pass the unit (--time-unit / time_unit=)")
            unit, how = "s", "from the values (fractional seconds, steps between 1 ms and 1 s)" if not whole else "from the values (epoch time in s)"
    scale = TIME_UNITS[unit]
    if v.dtype.kind in "iu":
        rel = (v.astype(np.int64) - np.int64(v[0])).astype(np.float64) * scale
    else:
        rel = (v - v[0]) * scale
    return rel, f"{unit}, {how}"


def regrid(t, columns: dict, path, what: str):
    """Put samples stamped at `t` (seconds, increasing) on their uniform grid.

    The interval is the median step; each stamp goes to the nearest grid point counted step by
    step (so a slow drift of the clock does not accumulate), and the grid's origin and interval
    are then fitted to all stamps (least squares). A stamp farther than a quarter interval from
    its grid point is an error, as is a repeated or backward stamp; a grid point without a stamp
    is a missing sample (NaN) in every column. More than 20 % missing is refused (a change of
    rate, not dropped samples).

    Returns
    -------
    columns : dict
        The columns on the grid.
    sampling : dict
        ``rate_hz``, ``rate_source``, ``missing``, ``max_jitter_s``.
    """
    t = np.asarray(t, dtype=float)
    n = len(t)
    if n < 3:
        _fail(path, f"{what} has fewer than 3 samples, cannot infer the rate")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        k = int(bad[0])
        word = "repeats" if dt[k] == 0 else "goes backwards"
        _fail(path, f"{what} {word} at sample {k + 1} (row {k + 2}): {t[k + 1]:.9g} s after {t[k]:.9g} s; sort or clean the stamps")
    med = float(np.median(dt))
    steps = np.rint(dt / med).astype(np.int64)
    if steps.min() < 1:
        k = int(np.argmin(steps))
        _fail(path, f"{what}: sample {k + 1} (row {k + 2}) comes {dt[k]:.6g} s after the previous one, less than half the "
                    f"median interval {med:.6g} s")
    grid = np.concatenate([[0], np.cumsum(steps)])
    total = int(grid[-1]) + 1
    missing = total - n
    if missing > MAX_MISSING * total:
        k = int(np.flatnonzero(steps != 1)[0])
        _fail(path, f"{what} is not uniformly sampled: step {k + 1} (sample {k} to {k + 1}) is {dt[k]:.6g} s against a median "
                    f"of {med:.6g} s, and {missing} of {total} grid points ({100 * missing / total:.0f} %) would be missing; "
                    "the rate changes within the record: cut or resample it")
    # least-squares origin and interval over all stamps (k as integers, exact)
    kk = grid.astype(np.float64)
    kc = kk - kk.mean()
    T = float(np.dot(kc, t - t.mean()) / np.dot(kc, kc))
    t0 = float(t.mean() - T * kk.mean())
    jitter = np.abs(t - (t0 + T * kk))
    worst = int(np.argmax(jitter))
    if jitter[worst] > T / 4:
        _fail(path, f"{what}: sample {worst} (row {worst + 1}) is {jitter[worst]:.6g} s off the uniform grid of {T:.6g} s, more "
                    "than a quarter interval: the stamps are not a uniformly sampled record")
    out = {}
    for name, v in columns.items():
        if missing:
            g = np.full(total, np.nan)
            g[grid] = v
            out[name] = g
        else:
            out[name] = v
    return out, {"rate_hz": 1.0 / T, "rate_source": what, "missing": int(missing), "max_jitter_s": float(jitter[worst])}


def rate_from_times(t, path, what="time column") -> float:
    """Sampling rate from time stamps in seconds (see :func:`regrid`)."""
    return regrid(t, {}, path, what)[1]["rate_hz"]


def _assemble(path, arrays: dict, *, fmt: str, time_column=None, time_unit=None, ignore_time=False, locate=None,
              units=None, defined=False, topic=None, stamps=None, notes=None) -> Record:
    """The common end of every reader: text columns set aside, the time column found and its
    unit decided, samples put on the time grid, units and sensor columns noted.

    `arrays` maps names to numpy arrays (numbers, datetimes or text as object); `locate(row,
    column_name)` gives (line, column) of a cell for error messages (text files).
    """
    notes = list(notes or [])
    names = list(arrays)
    text_cols = [n for n in names if arrays[n].dtype.kind in "OUS"]
    if text_cols:
        notes.append(f"text column(s) {', '.join(map(repr, text_cols))} set aside (not samples)")
    tname = None
    if stamps is None:
        if time_column is not None:
            if time_column not in arrays:
                _fail(path, f"no time column {time_column!r}; columns are {names}")
            tname = time_column
        else:
            cands = [n for n in names if is_time_name(n) and n not in text_cols]
            # a sensor's own stamp is preferred over a receive time (rostopic: field.header.stamp over %time)
            cands.sort(key=lambda n: n.strip().lower() != "field.header.stamp")
            tname = cands[0] if cands else None
    cols = {}
    for n in names:
        if n == tname or n in text_cols:
            continue
        a = arrays[n]
        if a.dtype.kind == "M":
            notes.append(f"datetime column {n!r} set aside")
            continue
        if a.dtype.kind not in "iufb":
            text_cols.append(n)
            continue
        cols[n] = np.ascontiguousarray(a, dtype=np.float64)
        i = first_inf(cols[n])
        if i is not None:
            line, col = locate(i, n) if locate else (None, None)
            _fail(path, f"infinite value in column {n!r}" + ("" if line else f" at row {i + 1}"), line=line, col=col)
    for n in [k for k in names if k in ROS_TIME_NAMES_EXTRA and k in cols]:
        cols.pop(n)  # the other ROS time columns (%time, seq) are not samples
    if not cols:
        _fail(path, "holds only a time column, no samples" if tname or stamps is not None else "has no numeric column")
    sampling = None
    rate = None
    if ignore_time:
        if tname or stamps is not None:
            notes.append(f"time {'column ' + repr(tname) if tname else 'stamps'} ignored (--ignore-time): rows taken as uniform samples")
    elif tname is not None or stamps is not None:
        if stamps is not None:
            t, how = stamps
            what = how
        else:
            t, unit_how = clock_seconds(tname, arrays[tname], path, time_unit)
            what = f"time column {tname!r} ({unit_how})"
        cols, sampling = regrid(t, cols, path, what)
        rate = sampling["rate_hz"]
        notes.append(f"rate {rate:.6g} Hz from {what}")
        if sampling["missing"]:
            notes.append(f"{sampling['missing']} missing sample(s) (gaps in the time stamps) set to NaN")
    units = dict(units or {})
    for n in cols:
        if n not in units:
            u = unit_from_name(n)
            if u is not None:
                units[n] = u.name
    sensors = [n for n in cols if n in units]
    default = sensors if defined and sensors else list(cols)
    return Record(cols, rate, str(path), notes, units, defined, default, text_cols, sampling, topic, fmt)


# --- text -----------------------------------------------------------------------------------------


HEAD_BYTES = 1 << 20  # what is read to decide the layout (header, delimiter, decimal mark)


def _is_gzip(path: pathlib.Path) -> bool:
    with path.open("rb") as fh:
        return fh.read(2) == b"\x1f\x8b"


def _head_bytes(path: pathlib.Path, limit: int = HEAD_BYTES):
    """The first `limit` bytes of the (decompressed) file, checked for being text, and whether
    the file is longer (the head then ends at the last whole line)."""
    try:
        with (gzip.open(path, "rb") if _is_gzip(path) else path.open("rb")) as fh:
            head = fh.read(limit + 1)
    except (OSError, EOFError) as exc:
        _fail(path, f"is a damaged gzip file ({exc})")
    if b"\x00" in head[:65536]:
        _fail(path, "is a binary file, not text (expected CSV/TSV/whitespace columns, .npy, .parquet or a ROS bag)")
    if len(head) > limit:
        return head[: head.rfind(b"\n", 0, limit) + 1] or head[:limit], True
    return head, False


def _open_bytes(path: pathlib.Path) -> bytes:
    """The whole (decompressed) file (the whitespace reader, and the error paths that name a line)."""
    _head_bytes(path)
    raw = path.read_bytes()
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError) as exc:
            _fail(path, f"is a damaged gzip file ({exc})")
    return raw


_LINE_END = re.compile(r"\r\n|\n|\r")


def _split_lines(text: str) -> list:
    """Lines as a CSV reader counts them (\\n, \\r\\n or \\r ends a line; a form feed does not)."""
    return _LINE_END.split(text)


def _decode(path, raw: bytes) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        _fail(path, f"is not UTF-8 text (byte {exc.start})")


_SPLIT_WS = re.compile(r"[ \t]+")
_DECIMAL_COMMA = re.compile(r"^[+-]?\d+,\d+([eE][+-]?\d+)?$")


def _is_number(tok: str) -> bool:
    try:
        float(tok)
        return True
    except ValueError:
        return False


def _layout(path, text: str):
    """Where the header and the data start, the delimiter and the decimal mark, from the first
    lines: returns (names or None, index of the first data line, delimiter or None for blanks,
    decimal mark, the header's line number or None)."""
    lines = _split_lines(text)
    comments = []  # (index, text) of the comment lines before the first other line
    first = None
    for i, line in enumerate(lines):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            comments.append((i, s))
            continue
        first = i
        break
    if first is None:
        _fail(path, "holds no data (empty, or only comments)")
    line0 = lines[first].split("#", 1)[0].strip() if not lines[first].lstrip().startswith("%") else lines[first].strip()
    delim = next((d for d in (";", "\t", ",") if d in line0), None)
    split = (lambda s: [c.strip() for c in s.split(delim)]) if delim else (lambda s: _SPLIT_WS.split(s.strip()))
    cells = split(line0)
    decimal = "."
    if delim == ";":
        probe = cells
        nxt = next((lines[j] for j in range(first + 1, min(len(lines), first + 50)) if lines[j].strip() and not lines[j].lstrip().startswith("#")), None)
        if nxt is not None:
            probe = probe + split(nxt)
        if any(_DECIMAL_COMMA.match(c) for c in probe):
            decimal = ","
    num = (lambda c: _is_number(c.replace(",", ".") if decimal == "," else c)) if decimal == "," else _is_number
    if not all(num(c) or c == "" for c in cells):
        # the first line holds names: it is the header (quoted names unquoted)
        if delim:
            cells = [c.strip() for c in next(csv.reader([line0], delimiter=delim))]
        names = [c if c else f"col{j + 1}" for j, c in enumerate(cells)]
        data = next((j for j in range(first + 1, len(lines)) if lines[j].strip() and not lines[j].lstrip().startswith("#")), None)
        if data is None:
            _fail(path, "has a header but no data rows", line=first + 1)
        return names, data, delim, decimal, first + 1
    # the first line is data; a comment line just before it with as many fields is the header
    # (EuRoC: "#timestamp [ns],w_RS_S_x [rad s^-1],...")
    if comments:
        idx, c = comments[-1]
        body = c.lstrip("#").strip()
        cand = [x.strip() for x in next(csv.reader([body], delimiter=delim))] if delim else split(body)
        if len(cand) == len(cells) and not all(num(x) for x in cand):
            return [x if x else f"col{j + 1}" for j, x in enumerate(cand)], first, delim, decimal, idx + 1
    return None, first, delim, decimal, None


def read_text(path, time_column=None, time_unit=None, ignore_time=False) -> Record:
    """Delimited text: comma, semicolon (with decimal commas), tab or whitespace separated; ``#``
    starts a comment; a header line of names (also as a ``#`` comment, as EuRoC writes it; quoted
    names are unquoted); text columns are set aside; a time column gives the rate (see
    :func:`_assemble`). The layout is decided from the first megabyte; delimited text is then
    read by pyarrow's CSV reader straight from the file (decompressing as it goes), so the text
    itself is never held in memory."""
    path = pathlib.Path(path)
    head, longer = _head_bytes(path)
    complete = not longer  # the head is the whole file
    try:
        head_text = _decode(path, head)
        names, start, delim, decimal, header_line = _layout(path, head_text)
    except FileFormatError:
        if complete:
            raise
        head_text = _decode(path, _open_bytes(path))  # a first data line beyond the first megabyte
        names, start, delim, decimal, header_line = _layout(path, head_text)
    cache = {}

    def lines():
        """Every line of the file (only where a message must name one)."""
        if "lines" not in cache:
            cache["lines"] = _split_lines(head_text) if complete else _split_lines(_decode(path, _open_bytes(path)))
        return cache["lines"]

    def locate(row: int, name: str):
        """Line and column of data row `row` (0-based, comments and blank lines skipped)."""
        k = -1
        all_lines = lines()
        for j in range(start, len(all_lines)):
            s = all_lines[j].strip()
            if s and not s.startswith("#"):
                k += 1
                if k == row:
                    return j + 1, (names.index(name) + 1 if names and name in names else None)
        return None, None

    if names and len(set(names)) != len(names):
        _fail(path, f"header repeats a column name: {names}", line=header_line)
    if delim is None:
        arrays, names = _read_whitespace(path, lines(), start, names)
    else:
        arrays, names = _read_delimited(path, _split_lines(head_text)[start], lines, start, names, delim, decimal, locate,
                                        head=(head_text, complete))
    if len(set(names)) != len(names):
        _fail(path, f"header repeats a column name: {names}", line=header_line)
    fmt = "csv"
    units, defined, topic = {}, False, None
    low = [n.lower() for n in names]
    if any(n.startswith("field.") for n in low):
        fmt, defined = "rostopic", True
        for n in names:
            if n.lower().startswith("field.angular_velocity."):
                units[n] = "rad/s"
            elif n.lower().startswith("field.linear_acceleration."):
                units[n] = "m/s^2"
    elif any(re.match(r"^[wa]_rs_s_[xyz]", n) for n in low):
        fmt, defined = "euroc", True
        for n in names:
            if re.match(r"^w_rs_s_[xyz]", n.lower()):
                units[n] = "rad/s"
            elif re.match(r"^a_rs_s_[xyz]", n.lower()):
                units[n] = "m/s^2"
    notes = [f"{fmt} layout" + (", decimal commas" if decimal == "," else "")] if fmt != "csv" or decimal == "," else []
    return _assemble(path, arrays, fmt=fmt, time_column=time_column, time_unit=time_unit, ignore_time=ignore_time,
                     locate=locate, units=units, defined=defined, topic=topic, notes=notes)


def _read_whitespace(path, lines, start, names):
    """Whitespace-separated columns (comments after ``#``), with line and column of any bad cell."""
    rows = []
    for no in range(start, len(lines)):
        s = lines[no].split("#", 1)[0].strip()
        if s:
            rows.append((no + 1, s))
    ncol = len(names) if names else len(_SPLIT_WS.split(rows[0][1]))
    names = names or [f"col{i + 1}" for i in range(ncol)]
    flat = []
    for no, s in rows:
        cells = _SPLIT_WS.split(s)
        if len(cells) != ncol:
            _fail(path, f"has {len(cells)} fields where the {'header' if names else 'first row'} has {ncol} (ragged rows)", line=no)
        flat.append(cells)
    try:
        data = np.array(flat, dtype=float)
    except ValueError:
        for no, s in rows:
            for j, c in enumerate(_SPLIT_WS.split(s), start=1):
                if not _is_number(c):
                    _fail(path, f"non-numeric value {c!r} in column {names[j - 1]!r}", line=no, col=j)
        raise
    return {n: data[:, j] for j, n in enumerate(names)}, names


def _read_delimited(path, first_line, lines, start, names, delim, decimal, locate, head=None):
    """Delimited text through pyarrow's CSV reader, streamed from the file; `lines()` gives
    every line, for messages only. The column types are first taken from the first megabyte
    (`head`: its text and whether it is the whole file), which saves pyarrow's type inference
    about half the memory of the table; a cell that does not fit them (a number turning into
    text, an integer column turning fractional) makes the reader start again with the types
    inferred over the whole file, which is also where every message about a cell comes from."""
    import pyarrow as pa
    import pyarrow.csv as pcsv

    bad_rows = []

    def on_bad(row):
        if row.text.lstrip().startswith("#"):
            return "skip"  # a comment line among the data
        bad_rows.append(row)
        return "error"

    first = first_line.split("#", 1)[0] if not first_line.lstrip().startswith("%") else first_line
    ncol = len(names) if names else len(first.split(delim))
    cols = names or [f"col{j + 1}" for j in range(ncol)]
    read_options = pcsv.ReadOptions(skip_rows=start, column_names=cols, encoding="utf8")
    parse_options = pcsv.ParseOptions(delimiter=delim, invalid_row_handler=on_bad)

    def convert(types=None):
        return pcsv.ConvertOptions(column_types=types, decimal_point=decimal, null_values=["", "nan", "NaN", "NAN", "NA", "null"],
                                   strings_can_be_null=True, quoted_strings_can_be_null=True)

    def source():
        return pa.input_stream(str(path), compression="gzip" if _is_gzip(path) else None)

    table = None
    types = _head_types(head, read_options, parse_options, convert()) if head is not None else None
    if types:
        try:
            table = pcsv.read_csv(source(), read_options=read_options, parse_options=parse_options, convert_options=convert(types))
        except pa.ArrowInvalid:
            bad_rows.clear()
    try:
        if table is None:
            table = pcsv.read_csv(source(), read_options=read_options, parse_options=parse_options, convert_options=convert())
    except pa.ArrowInvalid as exc:
        if bad_rows:
            txt = bad_rows[0].text
            all_lines = lines()
            line = next((j + 1 for j in range(start, len(all_lines)) if all_lines[j] == txt or all_lines[j].rstrip("\r") == txt), None)
            got = bad_rows[0].actual_columns
            _fail(path, f"has {got} fields where the {'header' if names else 'first row'} has {ncol} (ragged rows)", line=line)
        _fail(path, f"cannot be read as delimited text ({exc})")

    def text_cells(name, vals):
        conv = _numbers(vals, decimal)
        present = np.array([v is not None for v in vals])
        failed = present & np.isnan(conv) & ~np.array([isinstance(v, str) and v.strip().lower() == "nan" for v in vals])
        if failed.any() and failed.sum() < present.sum():
            i = int(np.flatnonzero(failed)[0])
            line, c = locate(i, name)
            _fail(path, f"non-numeric value {vals[i]!r} in column {name!r}", line=line, col=c)
        return vals.astype(object) if failed.any() else conv

    arrays = _arrow_arrays(table, text_cells)
    del table
    pa.default_memory_pool().release_unused()  # the table's buffers go back to the system
    return arrays, cols


def _head_types(head, read_options, parse_options, convert_options):
    """Column types of the first megabyte's complete lines, where they are numbers: float64, or
    int64 for an integer column (time stamps in ns); None when the head says nothing useful."""
    import pyarrow as pa
    import pyarrow.csv as pcsv

    text, complete = head
    raw = text.encode("utf8")
    if not complete:
        raw = raw[: raw.rfind(b"\n") + 1]
    try:
        t = pcsv.read_csv(pa.py_buffer(raw), read_options=read_options,
                          parse_options=pcsv.ParseOptions(delimiter=parse_options.delimiter, invalid_row_handler=lambda row: "skip"),
                          convert_options=convert_options)
    except (pa.ArrowInvalid, ValueError):
        return None
    types = {}
    for name, typ in zip(t.column_names, t.schema.types):
        if pa.types.is_floating(typ):
            types[name] = pa.float64()
        elif pa.types.is_integer(typ):
            types[name] = pa.int64()
    return types or None


def _arrow_arrays(table, text_cells=None) -> dict:
    """numpy arrays of an Arrow table's columns: integers without nulls as int64 (time stamps
    keep every bit), other numbers as float64 (null -> NaN), timestamps and dates as
    datetime64[ns], booleans and text as objects (set aside as text later).
    `text_cells(name, values)`, when given, may turn a text column into numbers (CSV cells).

    Numbers and times are copied from the Arrow buffers chunk by chunk into one numpy array:
    pyarrow's own ``to_numpy`` imports pandas (0.3 s and ~50 MB of resident memory) and joins the
    chunks into a second copy first."""
    import pyarrow as pa

    arrays = {}
    for i, name in enumerate(table.column_names):
        col = table.column(i)
        typ = col.type
        if pa.types.is_timestamp(typ) or pa.types.is_date(typ):
            arrays[name] = _from_buffers(col, pa.timestamp("ns"), np.int64, pa.int64(), np.iinfo(np.int64).min).view("datetime64[ns]")
        elif pa.types.is_integer(typ) and col.null_count == 0:
            arrays[name] = _from_buffers(col, pa.int64(), np.int64)
        elif pa.types.is_floating(typ) or pa.types.is_integer(typ) or pa.types.is_null(typ) or pa.types.is_decimal(typ):
            arrays[name] = _from_buffers(col, pa.float64(), np.float64, fill=np.nan)
        elif text_cells is not None and (pa.types.is_string(typ) or pa.types.is_large_string(typ)):
            arrays[name] = text_cells(name, np.array(col.to_pylist(), dtype=object))
        else:
            arrays[name] = np.array(col.to_pylist(), dtype=object)
        del col
    return arrays


def _fill_arrays(tables, n: int) -> dict:
    """The numpy arrays of :func:`_arrow_arrays` for a table that arrives in pieces (`tables`,
    together `n` rows), each piece copied into arrays of length n made at the first piece. A
    column whose type widens in a later piece (an integer column meeting its first null) is
    converted once, as the whole table would have been."""
    out, pos = {}, 0
    for t in tables:
        k = t.num_rows
        for name, v in _arrow_arrays(t).items():
            dst = out.get(name)
            if dst is None:
                dst = out[name] = np.empty(n, dtype=v.dtype)
            elif dst.dtype != v.dtype:
                wide = np.result_type(dst.dtype, v.dtype) if dst.dtype.kind in "iuf" and v.dtype.kind in "iuf" else object
                dst = out[name] = dst.astype(wide)
            dst[pos:pos + k] = v
        pos += k
    if pos != n:
        raise FileFormatError(f"holds {pos} rows where its footer says {n}")
    return out


def _from_buffers(col, typ, dtype, via=None, fill=None) -> np.ndarray:
    """A fixed-width Arrow column (chunked) as one numpy array of `dtype`: each chunk cast to
    Arrow type `typ` (then to `via`, an integer type, where `typ` is a time), nulls set to `fill`,
    and its value buffer copied in place."""
    import pyarrow as pa
    import pyarrow.compute as pc

    out = np.empty(len(col), dtype=dtype)
    i = 0
    for ch in col.chunks:
        if ch.type != typ:
            ch = pc.cast(ch, typ)
        if via is not None:
            ch = pc.cast(ch, via)
        if ch.null_count:
            ch = pc.fill_null(ch, pa.scalar(fill, type=ch.type))
        k = len(ch)
        if k:
            out[i:i + k] = np.frombuffer(ch.buffers()[1], dtype=dtype, count=k, offset=ch.offset * out.itemsize)
        i += k
    return out


def _numbers(vals, decimal: str) -> np.ndarray:
    """Numbers from text cells (NaN where a cell is empty or not a number); a column whose first
    200 cells hold no number at all is text, returned as NaN without reading the rest."""
    out = np.full(len(vals), np.nan)
    present = [v for v in vals[:2000] if v is not None][:200]
    if present and not any(_is_number(v.strip().replace(",", ".") if decimal == "," else v.strip()) for v in present):
        return out
    for i, v in enumerate(vals):
        if v is None:
            continue
        s = v.strip().replace(",", ".") if decimal == "," else v.strip()
        try:
            out[i] = float(s)
        except ValueError:
            pass
    return out


def read_npy(path) -> Record:
    """A 1-D (one axis) or 2-D (samples x axes) ``.npy`` array of numbers; no time, no units.

    The file is memory-mapped, not read: a 1-D float64 array is analysed in place (the samples
    are pages of the file, loaded as the estimators reach them), and each column of a 2-D array
    or of another number type is one float64 copy, so no more than one copy of the data is
    ever made."""
    path = pathlib.Path(path)
    try:
        arr = np.load(path, allow_pickle=False, mmap_mode="r")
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
    cols = {}
    for j in range(arr.shape[1]):
        col = np.ascontiguousarray(arr[:, j], dtype=np.float64)  # a view where it already is one
        i = first_inf(col)
        if i is not None:
            _fail(path, f"infinite value at sample {i}, axis {j}")
        cols[f"col{j + 1}"] = col
    return Record(cols, None, str(path), default_columns=list(cols), format="npy")


def first_inf(a, block: int = 1 << 20):
    """Index of the first infinite value of a 1-D array, or None; looked for block by block, so
    that no mask the size of the record is made."""
    for s in range(0, len(a), block):
        hit = np.isinf(a[s:s + block])
        if hit.any():
            return s + int(np.argmax(hit))
    return None


def read_parquet(path, time_column=None, time_unit=None, ignore_time=False) -> Record:
    """A Parquet table: numeric columns are axes, a time-named or datetime column gives the rate."""
    path = pathlib.Path(path)
    try:
        import pyarrow.parquet as pq
    except ImportError:
        _fail(path, "reading Parquet needs pyarrow: pip install pyarrow")
    import pyarrow as pa

    try:
        pf = pq.ParquetFile(path)
        names = pf.schema_arrow.names
        n = pf.metadata.num_rows
        if n == 0:
            _fail(path, f"holds no rows (columns {names})")
        # row group by row group into arrays of the record's length: one row group of Arrow data
        # at a time beside the numpy arrays, so the record is held once, not twice (a file
        # written as one row group is held twice while it is read); pyarrow's iter_batches
        # would keep every batch's buffers until the end
        arrays = _fill_arrays((pf.read_row_group(i) for i in range(pf.metadata.num_row_groups)), n)
        pa.default_memory_pool().release_unused()
    except FileFormatError:
        raise
    except Exception as exc:  # pyarrow raises several types
        _fail(path, f"is not a readable Parquet file ({exc})")
    if time_column is None:
        times = [n for n, v in arrays.items() if v.dtype.kind == "M"]
        if times and not any(is_time_name(n) for n in arrays):
            time_column = times[0]
    return _assemble(path, arrays, fmt="parquet", time_column=time_column, time_unit=time_unit, ignore_time=ignore_time)


IMU_COLUMNS = {"wx_rad_s": "rad/s", "wy_rad_s": "rad/s", "wz_rad_s": "rad/s", "ax_mps2": "m/s^2", "ay_mps2": "m/s^2", "az_mps2": "m/s^2"}


def read_bag(path, topic=None, ignore_time=False) -> Record:
    """The angular velocity (rad/s) and linear acceleration (m/s^2) of a ``sensor_msgs/Imu``
    topic of a ROS 1 (``.bag``) or ROS 2 (directory or ``.db3``/``.mcap``) bag, through the
    pure-Python `rosbags` library; the header stamps give the time grid."""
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
            t, v = [], []
            for c, _, raw in reader.messages(connections=[conn]):
                msg = reader.deserialize(raw, c.msgtype)
                t.append(int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec))
                av, la = msg.angular_velocity, msg.linear_acceleration
                v.append((av.x, av.y, av.z, la.x, la.y, la.z))
    except FileFormatError:
        raise
    except Exception as exc:
        _fail(path, f"is not a readable ROS bag ({type(exc).__name__}: {exc})")
    if len(v) < 3:
        _fail(path, f"topic {conn.topic!r} has only {len(v)} messages")
    v = np.asarray(v, dtype=float)
    ns = np.asarray(t, dtype=np.int64)
    order = np.argsort(ns, kind="stable")  # bags store messages by receive time; the grid is the stamps'
    ns, v = ns[order], v[order]
    arrays = {name: np.ascontiguousarray(v[:, j]) for j, name in enumerate(IMU_COLUMNS)}
    stamps = ((ns - ns[0]).astype(np.float64) * 1e-9, f"header stamps of {conn.topic!r}")
    return _assemble(path, arrays, fmt="bag", ignore_time=ignore_time, units=dict(IMU_COLUMNS), defined=True,
                     topic=conn.topic, stamps=stamps, notes=[f"topic {conn.topic} (sensor_msgs/Imu: rad/s and m/s^2)"])


def read(path, *, time_column=None, topic=None, time_unit=None, ignore_time=False) -> Record:
    """Read `path` by its kind (extension, magic bytes).

    Parameters
    ----------
    path : path-like
    time_column : str, optional
        The time column (default: one named t, time, timestamp, ..., or a datetime column).
    topic : str, optional
        ROS bag topic (default: the first ``sensor_msgs/Imu``).
    time_unit : {"s", "ms", "us", "ns"}, optional
        Unit of the time column when its name does not say (see :func:`clock_seconds`).
    ignore_time : bool, default False
        Ignore the time column or stamps: the rows are taken as uniform samples (the caller
        gives the rate).
    """
    path = pathlib.Path(path)
    if not path.exists():
        _fail(path, "no such file or directory")
    if path.is_dir():
        if (path / "metadata.yaml").exists():
            return read_bag(path, topic, ignore_time)
        _fail(path, "is a directory (a ROS 2 bag directory needs its metadata.yaml)")
    if path.stat().st_size == 0:
        _fail(path, "is empty")
    with path.open("rb") as fh:
        head = fh.read(16)
    if head.startswith(b"\x93NUMPY") or path.suffix.lower() == ".npy":
        return read_npy(path)
    if head.startswith(b"PAR1") or path.suffix.lower() in (".parquet", ".pq"):
        return read_parquet(path, time_column, time_unit, ignore_time)
    if head.startswith(b"#ROSBAG") or path.suffix.lower() in (".bag", ".db3", ".mcap"):
        return read_bag(path, topic, ignore_time)
    return read_text(path, time_column, time_unit, ignore_time)


def write_csv(path, columns: dict, header=True):
    """Write columns as CSV (used by ``dynavar simulate``), 17 significant digits: every double
    reads back exactly (an integrated angle or a large bias keeps its last bits)."""
    names = list(columns)
    arr = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    buf = io.StringIO()
    np.savetxt(buf, arr, delimiter=",", header=",".join(names) if header else "", comments="", fmt="%.17g")
    pathlib.Path(path).write_text(buf.getvalue())


__all__ = ["Record", "FileFormatError", "read", "read_text", "read_npy", "read_parquet", "read_bag", "rate_from_times",
           "regrid", "clock_seconds", "write_csv"]
