"""Fuzzing the file readers: whatever the bytes, ``dynavar.io.read`` returns a well-formed
:class:`~dynavar.io.Record` or raises :class:`~dynavar.io.FileFormatError` naming the file;
never another exception, a crash or a hang.

The examples come from hypothesis: text built from the pieces real files are made of (numbers
in several spellings, separators, headers, comments, stray bytes), ``.npy`` files of many dtypes
and shapes, Parquet tables of mixed column types, and truncations and byte flips of all three.
The corpus is ``tests/fuzz_corpus``: ``seeds/`` holds the files that made a reader fail (each
now refused with its reason) and awkward valid ones, all replayed on every run;
``hypothesis/`` is hypothesis' example database, where a new failure is kept and replayed first
until it is fixed (then turn it into a seed file).
``DYNAVAR_FUZZ_EXAMPLES`` sets how many examples each target tries (default 60, a CI-sized run;
a longer local session: ``DYNAVAR_FUZZ_EXAMPLES=5000 python -m pytest tests/test_fuzz_readers.py``).
"""

import io
import os
import pathlib
import tempfile

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.database import DirectoryBasedExampleDatabase  # noqa: E402

from dynavar.io import FileFormatError, Record, read  # noqa: E402

CORPUS = pathlib.Path(__file__).parent / "fuzz_corpus"
FUZZ = settings(
    max_examples=int(os.environ.get("DYNAVAR_FUZZ_EXAMPLES", "60")),
    deadline=5000,
    database=DirectoryBasedExampleDatabase(str(CORPUS / "hypothesis")),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def _check(raw: bytes, suffix: str):
    """Write `raw` to a file and read it: the contract of every reader."""
    with tempfile.TemporaryDirectory() as d:
        path = pathlib.Path(d) / f"fuzz{suffix}"
        path.write_bytes(raw)
        try:
            rec = read(path)
        except FileFormatError as exc:
            assert str(path) in str(exc), exc  # the message names the file
            return None
    assert isinstance(rec, Record)
    assert rec.columns, "a record without columns"
    lengths = {len(v) for v in rec.columns.values()}
    assert len(lengths) == 1 and lengths.pop() >= 1
    for name, v in rec.columns.items():
        assert isinstance(v, np.ndarray) and v.dtype == np.float64 and v.ndim == 1, name
        assert not np.isinf(v).any(), name  # inf is refused, NaN is a missing sample
    assert rec.rate is None or (np.isfinite(rec.rate) and rec.rate > 0)
    return rec


# --- text -------------------------------------------------------------------------------------

NUMBER = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr),
    st.integers(min_value=-(10**25), max_value=10**25).map(str),
    st.sampled_from(["nan", "NaN", "-inf", "inf", "1e999", "-0", "0x1A", "1,5", "1.5.2", "", " ", "+", "-", "e5", "1e", "١٢"]),
)
WORD = st.sampled_from(["time", "t", "timestamp", "gx", "gy", "gz", "rate_dps", "#", "% comment", "x", "label", '"quoted"', "time,time"])
SEP = st.sampled_from([",", ";", "\t", " ", "  ", ", ", "|"])


@st.composite
def text_files(draw):
    sep = draw(SEP)
    ncol = draw(st.integers(1, 5))
    lines = []
    if draw(st.booleans()):
        lines.append(sep.join(draw(st.lists(WORD, min_size=1, max_size=ncol + 1))))
    for _ in range(draw(st.integers(0, 40))):
        kind = draw(st.integers(0, 9))
        if kind == 0:
            lines.append(draw(st.sampled_from(["", "# a comment", "   ", "\x0c"])))
        elif kind == 1:
            lines.append(sep.join(draw(st.lists(st.one_of(NUMBER, WORD), min_size=0, max_size=ncol + 2))))
        else:
            lines.append(sep.join(draw(st.lists(NUMBER, min_size=ncol, max_size=ncol))))
    text = draw(st.sampled_from(["\n", "\r\n", "\r"])).join(lines)
    raw = text.encode("utf-8")
    if draw(st.integers(0, 9)) == 0:  # stray bytes somewhere
        pos = draw(st.integers(0, len(raw)))
        raw = raw[:pos] + draw(st.binary(min_size=1, max_size=8)) + raw[pos:]
    if draw(st.integers(0, 4)) == 0:
        import gzip

        raw = gzip.compress(raw)
        if draw(st.booleans()):
            raw = raw[: draw(st.integers(0, len(raw)))]
    return raw


@FUZZ
@given(text_files(), st.sampled_from([".csv", ".txt", ".tsv", ".csv.gz", ""]))
def test_text_reader_never_fails_badly(raw, suffix):
    _check(raw, suffix)


@FUZZ
@given(st.binary(max_size=512), st.sampled_from([".csv", ".npy", ".parquet", ".bag", ""]))
def test_random_bytes_never_fail_badly(raw, suffix):
    _check(raw, suffix)


# --- .npy ---------------------------------------------------------------------------------------

DTYPES = ["f8", "f4", "f2", "i8", "i4", "u1", "u8", "b1", "c16", "U3", "M8[s]", "m8[ms]", "V4"]


@st.composite
def npy_files(draw):
    dtype = draw(st.sampled_from(DTYPES))
    shape = draw(st.sampled_from([(0,), (1,), (5,), (7, 3), (4, 1), (2, 2, 2), (3, 0), ()]))
    n = int(np.prod(shape)) if shape else 1
    vals = draw(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=n, max_size=n))
    with np.errstate(all="ignore"):
        base = np.array(vals, dtype="f8").reshape(shape)
        try:
            arr = base.astype(dtype)
        except (TypeError, ValueError):
            arr = np.zeros(shape, dtype=dtype)
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    raw = buf.getvalue()
    cut = draw(st.integers(0, 3))
    if cut == 0:
        raw = raw[: draw(st.integers(0, len(raw)))]
    elif cut == 1 and raw:
        pos = draw(st.integers(0, len(raw) - 1))
        raw = raw[:pos] + bytes([raw[pos] ^ draw(st.integers(1, 255))]) + raw[pos + 1 :]
    return raw


@FUZZ
@given(npy_files())
def test_npy_reader_never_fails_badly(raw):
    _check(raw, ".npy")


# --- Parquet ------------------------------------------------------------------------------------


@st.composite
def parquet_files(draw):
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    n = draw(st.integers(0, 12))
    cols = {}
    for j in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["float", "int", "str", "time", "null", "bool", "timestamp"]))
        name = draw(st.sampled_from(["gx", "gy", "time", "t", "label", f"c{j}", "timestamp"]))
        if kind == "float":
            v = pa.array(draw(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=n, max_size=n)), pa.float64())
        elif kind == "int":
            v = pa.array(draw(st.lists(st.integers(-(2**62), 2**62), min_size=n, max_size=n)), pa.int64())
        elif kind == "str":
            v = pa.array(draw(st.lists(st.text(max_size=4), min_size=n, max_size=n)), pa.string())
        elif kind == "time":
            v = pa.array([float(i) * draw(st.sampled_from([0.01, 1.0, -1.0, 0.0])) for i in range(n)], pa.float64())
        elif kind == "null":
            v = pa.nulls(n, pa.float64())
        elif kind == "bool":
            v = pa.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)), pa.bool_())
        else:
            v = pa.array(np.arange(n, dtype="int64") * 10_000_000, pa.timestamp("ns"))
        cols[name] = v
    buf = io.BytesIO()
    pq.write_table(pa.table(cols), buf)
    raw = buf.getvalue()
    if draw(st.integers(0, 3)) == 0:
        raw = raw[: draw(st.integers(0, len(raw)))]
    return raw


@FUZZ
@given(parquet_files())
def test_parquet_reader_never_fails_badly(raw):
    _check(raw, ".parquet")


# --- what the fuzzing found, kept as files and as named cases ---------------------------------------

SEEDS = sorted((CORPUS / "seeds").iterdir())


@pytest.mark.parametrize("path", SEEDS, ids=[p.name for p in SEEDS])
def test_corpus_seed_files(path):
    # the files that made a reader fail before (an empty or damaged .npy, a Parquet file of only
    # a time column or of no rows, ...), and a few awkward but valid ones
    suffix = "".join(path.suffixes)
    _check(path.read_bytes(), suffix)


def test_seeds_that_are_bad_are_refused_with_the_reason():
    why = {
        "empty_1d.npy": "holds no samples",
        "no_columns.npy": "holds no samples",
        "damaged_header.npy": "is not a readable .npy array",
        "datetime.npy": "not numbers",
        "time_only.parquet": "holds only a time column",
        "zero_rows.parquet": "holds no rows",
        "truncated.csv.gz": "damaged gzip",
    }
    for name, reason in why.items():
        with pytest.raises(FileFormatError, match=reason):
            with tempfile.TemporaryDirectory() as d:
                path = pathlib.Path(d) / name
                path.write_bytes((CORPUS / "seeds" / name).read_bytes())
                read(path)



@pytest.mark.parametrize(
    "raw, suffix",
    [
        (b"gx,gy\n1,2\n3\n", ".csv"),  # a short row
        (b"\xef\xbb\xbf1\n2\n3\n", ".csv"),  # a UTF-8 byte order mark
        (b"1e999\n2\n3\n", ".csv"),  # overflows to inf
        (b"\x1f\x8b\x08\x00", ".csv.gz"),  # a truncated gzip header
        (b"\x93NUMPY\x01\x00", ".npy"),  # a truncated .npy header
        (b"PAR1\x00\x00PAR1", ".parquet"),  # an empty Parquet shell
    ],
)
def test_known_hostile_files(raw, suffix):
    _check(raw, suffix)
