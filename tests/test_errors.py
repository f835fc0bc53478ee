"""Bad input: a clear ValueError naming the argument and value; never a crash or a wrong number."""

import numpy as np
import pytest

import dynavar
from dynavar import _core

FUNCS = [dynavar.adev, dynavar.oadev, dynavar.mdev, dynavar.tdev, dynavar.hdev, dynavar.ohdev, dynavar.totdev]
GOOD = np.random.default_rng(0).standard_normal(100)


@pytest.mark.parametrize("fn", FUNCS)
@pytest.mark.parametrize(
    "data, kwargs, exc, pattern",
    [
        ([], {}, dynavar.TooShortError, r"data: 0 samples"),
        ([1.0], {}, dynavar.TooShortError, r"samples given, at least"),
        ([np.nan] * 10, {}, dynavar.NoFiniteDataError, r"all NaN"),
        ([1.0, 2.0, np.inf, 3.0], {}, dynavar.NonFiniteError, r"data\[2\]=inf"),
        (np.ones((10, 3)), {}, dynavar.InvalidArgumentError, r"must be 1-D, got an array of shape \(10, 3\)"),
        ("1,2,3", {}, dynavar.InvalidArgumentError, r"must be a 1-D array of numbers, got a str"),
        (["a", "b", "c"], {}, dynavar.InvalidArgumentError, r"must hold numbers only"),
        (GOOD, {"rate": 0.0}, dynavar.InvalidArgumentError, r"rate=0 must be a finite number > 0"),
        (GOOD, {"rate": -2.0}, dynavar.InvalidArgumentError, r"rate=-2 must be"),
        (GOOD, {"rate": float("nan")}, dynavar.InvalidArgumentError, r"rate=NaN must be"),
        (GOOD, {"rate": "fast"}, dynavar.InvalidArgumentError, r"rate='fast' must be a number"),
        (GOOD, {"data_type": "voltage"}, dynavar.InvalidArgumentError, r"data_type='voltage' is not one of"),
        (GOOD, {"taus": "weekly"}, dynavar.InvalidArgumentError, r"taus='weekly' is not one of"),
        (GOOD, {"taus": [1.0, -3.0]}, dynavar.InvalidArgumentError, r"taus=\[1\] = -3 must be finite and > 0"),
        (GOOD, {"taus": [np.nan]}, dynavar.InvalidArgumentError, r"taus=\[0\] = NaN"),
    ],
)
def test_bad_input(fn, data, kwargs, exc, pattern):
    with pytest.raises(exc, match=pattern) as info:
        fn(data, **kwargs)
    assert isinstance(info.value, ValueError)


def test_hierarchy():
    for cls in (dynavar.InvalidArgumentError, dynavar.NonFiniteError, dynavar.TooShortError, dynavar.NoFiniteDataError):
        assert issubclass(cls, dynavar.DynavarError)
        assert issubclass(cls, ValueError)
    assert issubclass(dynavar.InternalError, RuntimeError)


def test_too_short_for_one_estimator_names_it():
    with pytest.raises(dynavar.TooShortError, match="hdev needs more data"):
        dynavar.hdev([1.0, 2.0, 3.0])
    # the same data are enough for oadev
    assert len(dynavar.oadev([1.0, 2.0, 3.0]).taus) == 1


def test_panic_in_core_becomes_internal_error():
    with pytest.raises(dynavar.InternalError, match="deliberate panic"):
        _core._panic_for_test()
    # the interpreter and the module keep working
    assert dynavar.oadev(GOOD).devs[0] > 0


def test_confidence_arguments():
    res = dynavar.oadev(GOOD)
    with pytest.raises(dynavar.InvalidArgumentError, match="level=1.5"):
        dynavar.confidence(res, level=1.5)
    with pytest.raises(dynavar.InvalidArgumentError, match="alpha=5"):
        dynavar.confidence(res, alpha=5)
