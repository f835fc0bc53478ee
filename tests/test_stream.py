"""Streams: DavarStream and KdtvarStream give the batch call's numbers whatever the chunking,
in bounded memory, and continue exactly from a checkpoint."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dynavar


def record(n=24_000, seed=41, angle=False):
    y = np.random.default_rng(seed).standard_normal(n) + 50.0
    y[n // 3 : n // 2] = 50.0 + 3.0 * (y[n // 3 : n // 2] - 50.0)
    y[n // 5] = np.nan
    return np.cumsum(y) * 1e-2 if angle else y


def pushed(stream, y, sizes):
    out, at, i = [], 0, 0
    while at < y.size:
        end = min(y.size, at + sizes[i % len(sizes)])
        out.append(stream.push(y[at:end]))
        at, i = end, i + 1
    out.append(stream.close())
    return out


def assert_same(parts, batch):
    cat = lambda name: np.concatenate([getattr(r, name) for r in parts])
    np.testing.assert_array_equal(cat("start"), batch.start)
    np.testing.assert_array_equal(cat("length"), batch.length)
    np.testing.assert_array_equal(cat("kurtosis"), batch.kurtosis)  # exact, not close
    np.testing.assert_array_equal(np.concatenate([r.ns for r in parts]), batch.ns)
    np.testing.assert_allclose(np.concatenate([r.devs for r in parts]), batch.devs, rtol=1e-12)
    np.testing.assert_array_equal(parts[0].taus, batch.taus)
    np.testing.assert_allclose(cat("epochs"), batch.epochs, rtol=0, atol=0)


@pytest.mark.parametrize("data_type", ["freq", "phase"])
@pytest.mark.parametrize("sizes", [[1], [7], [4096], [1, 3000, 17, 999, 2, 5000]])
def test_kdtvar_stream_equals_batch(sizes, data_type):
    y = record(angle=data_type == "phase")[: 9000 if sizes == [1] else None]
    kw = dict(min_window=300, max_window=1200, threshold=3.25, hop=11)
    batch = dynavar.kdtvar(y, 20.0, data_type, **kw)
    parts = pushed(dynavar.KdtvarStream(20.0, data_type, **kw), y, sizes)
    assert_same(parts, batch)


@settings(max_examples=15, deadline=None)
@given(sizes=st.lists(st.integers(1, 6000), min_size=1, max_size=8), est=st.sampled_from(["oadev", "mdev", "totdev", "hdev"]))
def test_davar_stream_equals_batch_for_any_chunking(sizes, est):
    y = record(12_000)
    batch = dynavar.davar(y, 5.0, window=800, hop=37, estimator=est)
    parts = pushed(dynavar.DavarStream(5.0, window=800, hop=37, estimator=est), y, sizes)
    assert_same(parts, batch)


@settings(max_examples=10, deadline=None)
@given(sizes=st.lists(st.integers(1, 5000), min_size=1, max_size=6), phase=st.booleans())
def test_kdtvar_stream_equals_batch_for_any_chunking(sizes, phase):
    dt = "phase" if phase else "freq"
    y = record(15_000, angle=phase)
    kw = dict(min_window=250, max_window=1000, threshold=3.3, hop=9)
    batch = dynavar.kdtvar(y, 2.0, dt, **kw)
    s = dynavar.KdtvarStream(2.0, dt, **kw)
    parts = pushed(s, y, sizes)
    assert_same(parts, batch)
    # each part's intervals are the batch surface's for the noise classes of the span
    want = batch.confidence(alpha=s.alpha)
    lo = np.concatenate([r.confidence().lo for r in parts if len(r.epochs)])
    np.testing.assert_allclose(lo, want.lo, rtol=1e-9)


def test_auto_threshold_from_the_calibration_span():
    y = record(30_000)
    s = dynavar.KdtvarStream(10.0, min_window=250, max_window=1000)
    assert s.calibration == 3000
    first = s.push(y[:2999])
    assert len(first.epochs) == 0 and s.params.threshold is None
    parts = [first] + pushed(s, y[2999:], [4000])
    batch = dynavar.kdtvar(y, 10.0, min_window=250, max_window=1000, reference_span=(0, 3000))
    assert s.params.threshold == batch.params.threshold
    assert_same(parts, batch)
    # the noise classes of every epoch's EDF come from the span
    np.testing.assert_array_equal(s.alpha, dynavar.classes.noise_classes(y[:3000], 10.0, "freq", batch.m, "totdev"))
    np.testing.assert_array_equal(parts[1].alpha, s.alpha)


def test_a_record_shorter_than_its_span_comes_out_at_close():
    y = record(2600)
    s = dynavar.KdtvarStream(1.0, min_window=250, max_window=1000)
    assert len(s.push(y).epochs) == 0
    last = s.close()
    batch = dynavar.kdtvar(y, min_window=250, max_window=1000, reference_span=(0, 2600))
    assert_same([last], batch)
    assert len(s.close().epochs) == 0


def test_checkpoint_continues_exactly_and_bad_states_are_refused():
    y = record(20_000, angle=True)
    kw = dict(min_window=300, max_window=900, fit=dict(units="deg/s", terms="NBK"))
    a = dynavar.KdtvarStream(10.0, "phase", **kw)
    head = pushed(a, y[:8001], [1234])[:-1]  # no close: the stream goes on
    b = dynavar.KdtvarStream.restore(a.state())
    ra, rb = a.push(y[8001:]), b.push(y[8001:])
    np.testing.assert_array_equal(ra.devs, rb.devs)
    np.testing.assert_array_equal(ra.fit.B, rb.fit.B)
    assert_same(head + [rb], dynavar.kdtvar(y, 10.0, "phase", min_window=300, max_window=900, reference_span=(0, 2700)))
    state = a.state()
    for i in range(0, len(state), max(1, len(state) // 40)):
        bad = bytearray(state)
        bad[i] ^= 0x04
        with pytest.raises(dynavar.InvalidArgumentError, match="state"):
            dynavar.KdtvarStream.restore(bytes(bad))
    with pytest.raises(dynavar.InvalidArgumentError, match="not a dynavar stream state"):
        dynavar.KdtvarStream.restore(b"\x89PNG\r\n\x1a\n" + bytes(100))
    with pytest.raises(dynavar.InvalidArgumentError, match="state of a KdtvarStream, not of a DavarStream"):
        dynavar.DavarStream.restore(state)
    with pytest.raises(dynavar.InvalidArgumentError, match="truncated|corrupted"):
        dynavar.KdtvarStream.restore(state[:-20])


def test_memory_stays_bounded():
    s = dynavar.KdtvarStream(100.0, min_window=2048, max_window=8192, threshold=3.1)
    rng = np.random.default_rng(3)
    held, out = 0, 0
    for _ in range(200):
        r = s.push(rng.standard_normal(10_000))
        held = max(held, s.buffered)
        out += len(r.epochs)
    assert s.samples == 2_000_000 and out > 1000
    # the longest window, a hop, a chunk and the trimming slack (64 Ki samples), twice at most
    assert held <= 2 * (8192 + 102 + 10_000 + 65_536), held


def test_fit_per_epoch_is_the_fit_of_the_result():
    y = record(20_000)
    s = dynavar.KdtvarStream(10.0, min_window=400, max_window=1600, threshold=3.3, fit=dict(units="deg/h", terms="NBK"))
    parts = [r for r in pushed(s, y, [5000]) if len(r.epochs)]
    batch = dynavar.kdtvar(y, 10.0, min_window=400, max_window=1600, threshold=3.3)
    want = batch.fit_noise(units="deg/h", terms="NBK", alpha=s.alpha)
    np.testing.assert_allclose(np.concatenate([r.fit.N for r in parts]), want.N, rtol=1e-9)
    np.testing.assert_allclose(np.concatenate([r.fit.B for r in parts]), want.B, rtol=1e-9)


@pytest.mark.parametrize(
    "call, error, pattern",
    [
        (lambda: dynavar.KdtvarStream(10.0, min_window=900, max_window=300), dynavar.InvalidArgumentError, r"min_window=900 must be <= max_window=300"),
        (lambda: dynavar.KdtvarStream(10.0, min_window=300, max_window=900, threshold="high"), dynavar.InvalidArgumentError, r"threshold='high'"),
        (lambda: dynavar.KdtvarStream(10.0, min_window=300, max_window=900, calibration=100), dynavar.InvalidArgumentError, r"calibration=100 must hold at least one longest window"),
        (lambda: dynavar.DavarStream(0.0, window=100), dynavar.InvalidArgumentError, r"rate"),
        (lambda: dynavar.DavarStream(1.0, window=100, fit=dict(unit="deg/h")), dynavar.InvalidArgumentError, r"fit="),
        (lambda: dynavar.DavarStream(1.0, window=100, estimator="xdev"), dynavar.InvalidArgumentError, r"estimator='xdev'"),
        (lambda: dynavar.DavarStream(1.0, window=100).push(np.ones((3, 3))), dynavar.InvalidArgumentError, r"chunk must be 1-D"),
        (lambda: dynavar.DavarStream(1.0, window=100).restore("text"), dynavar.InvalidArgumentError, r"state must be the bytes"),
    ],
)
def test_refusals(call, error, pattern):
    with pytest.raises(error, match=pattern):
        call()


def test_an_infinite_sample_is_refused_with_its_index_and_not_kept():
    s = dynavar.DavarStream(1.0, window=100)
    s.push(np.zeros(250))
    with pytest.raises(dynavar.NonFiniteError, match=r"data\[253\]=inf"):
        s.push(np.array([0.0, 1.0, 2.0, np.inf]))
    assert s.samples == 250


@pytest.mark.parametrize("estimator", ["oadev", "adev", "mdev", "tdev", "ohdev", "hdev"])
@pytest.mark.parametrize("data_type", ["freq", "phase"])
def test_static_stream_is_the_batch_curve(estimator, data_type):
    y = record(20_000, angle=data_type == "phase")
    s = dynavar.StaticStream(4.0, data_type, estimator=estimator, taus="all", max_tau=100.0)
    for c in np.array_split(y, 61):
        s.push(c)
    got = s.result()
    want = getattr(dynavar, estimator)(y, 4.0, data_type, taus=got.taus)
    np.testing.assert_array_equal(got.m, want.m)
    np.testing.assert_array_equal(got.ns, want.ns)
    np.testing.assert_allclose(got.devs, want.devs, rtol=1e-12)


def test_static_stream_against_allantools():
    allantools = pytest.importorskip("allantools")
    y = np.random.default_rng(8).standard_normal(5000)
    s = dynavar.StaticStream(1.0, taus="octave", max_tau=512)
    for c in np.array_split(y, 9):
        s.push(c)
    r = s.result()
    t, d, _, n = allantools.oadev(y, rate=1.0, data_type="freq", taus=r.taus)
    np.testing.assert_allclose(r.devs, d, rtol=1e-10)
    # the curve so far grows its taus with the record, as the batch call's would
    part = dynavar.StaticStream(1.0, taus="octave", max_tau=512)
    part.push(y[:100])
    assert part.result().m.max() == 32


def test_static_stream_refusals():
    with pytest.raises(dynavar.InvalidArgumentError, match="cannot be streamed"):
        dynavar.StaticStream(1.0, estimator="totdev", max_tau=10)
    with pytest.raises(dynavar.InvalidArgumentError, match="max_tau=None is needed for this tau grid"):
        dynavar.StaticStream(1.0, taus="all")
    with pytest.raises(dynavar.InvalidArgumentError, match="max_tau=-1"):
        dynavar.StaticStream(1.0, max_tau=-1)
    s = dynavar.StaticStream(1.0, max_tau=8)
    with pytest.raises(dynavar.NonFiniteError):
        s.push([1.0, np.inf])
    assert s.samples == 0


def test_static_stream_open_grid_and_checkpoint():
    y = record(30_000, angle=True)
    s = dynavar.StaticStream(2.0, "phase", estimator="ohdev")  # octave taus, no bound: as the batch curve
    s.push(y[:10_000])
    t = dynavar.StaticStream.restore(s.state())
    for c in (s, t):
        c.push(y[10_000:])
    a, b = s.result(), t.result()
    np.testing.assert_array_equal(a.devs, b.devs)
    want = dynavar.ohdev(y, 2.0, "phase")  # the record's NaN runs on through the cumulative sum
    np.testing.assert_array_equal(a.m, want.m)
    np.testing.assert_array_equal(a.dropped, want.dropped)
    np.testing.assert_allclose(a.devs, want.devs, rtol=1e-12)
    bad = bytearray(s.state())
    bad[20] ^= 1
    with pytest.raises(dynavar.InvalidArgumentError, match="corrupted"):
        dynavar.StaticStream.restore(bytes(bad))
    with pytest.raises(dynavar.InvalidArgumentError, match="not a dynavar curve stream state"):
        dynavar.StaticStream.restore(dynavar.DavarStream(1.0, window=100)._core.state())


def test_a_stream_result_keeps_no_samples_and_says_so():
    s = dynavar.DavarStream(10.0, window=500, calibration=500)
    r = s.push(record(3000))
    assert len(r.epochs) and r.kurtosis.shape == r.epochs.shape
    with pytest.raises(dynavar.InvalidArgumentError, match="holds no samples"):
        r.window(0)
    assert (s.rate, s.data_type, s.estimator, s.samples) == (10.0, "freq", "oadev", 3000)
    c = dynavar.StaticStream(10.0, "phase", estimator="mdev", max_tau=5.0)
    assert (c.rate, c.data_type, c.estimator, c.samples) == (10.0, "phase", "mdev", 0)
