"""Units of rate data and of the IEEE-952 noise coefficients.

Internally (in the model and the fit) every coefficient is expressed in the data's rate unit U
with time in seconds: Q [U s], N [U s^0.5], B [U], K [U s^-0.5], R [U s^-1], so that
``AVAR(tau) = 3 Q^2/tau^2 + N^2/tau + (2 ln2/pi) B^2 + K^2 tau/3 + R^2 tau^2/2`` with tau in
seconds (IEEE Std 952-1997, Annex C).

For angular rate units the coefficients are reported in the conventional units
Q in microradians, N in deg/sqrt(h), B in deg/h, K in deg/h^1.5 and R in deg/h^2
(ALGORITHMS.md section 4): with the rate in deg/h and tau in s,
``N[deg/sqrt(h)] = N[deg/h sqrt(s)] / 60``, ``K[deg/h^1.5] = K[deg/h/sqrt(s)] * 60``,
``R[deg/h^2] = R[deg/h/s] * 3600`` and ``Q[deg] = Q[deg/h s] / 3600``.
For ``units="1"`` (fractional frequency, or any unit you keep yourself) they stay internal.
"""

from __future__ import annotations

import math

from .errors import InvalidArgumentError

# deg/h per rate unit
_TO_DEG_PER_H = {"deg/h": 1.0, "deg/s": 3600.0, "rad/s": 3600.0 * 180.0 / math.pi, "dps": 3600.0}
UNITS = ("deg/h", "deg/s", "rad/s", "1")

REPORT_UNITS = {"Q": "urad", "N": "deg/sqrt(h)", "B": "deg/h", "K": "deg/h^1.5", "R": "deg/h^2"}
TERMS = "QNBKR"


def check_units(units) -> str:
    if units == "dps":
        units = "deg/s"
    if units not in UNITS:
        raise InvalidArgumentError(f"units={units!r} is not one of {', '.join(map(repr, UNITS))}")
    return units


def internal_units(units: str) -> dict:
    u = "rate unit" if units == "1" else units
    return {"Q": f"{u}*s", "N": f"{u}*sqrt(s)", "B": u, "K": f"{u}/sqrt(s)", "R": f"{u}/s"}


def to_report_factor(term: str, units: str) -> float:
    """Factor turning an internal coefficient (rate unit U, seconds) into its report unit."""
    if units == "1":
        return 1.0
    f = _TO_DEG_PER_H[units]  # U -> deg/h
    return {
        "Q": f / 3600.0 * math.pi / 180.0 * 1e6,  # deg/h*s -> deg -> urad
        "N": f / 60.0,
        "B": f,
        "K": f * 60.0,
        "R": f * 3600.0,
    }[term]


def report_units(units: str) -> dict:
    return dict(REPORT_UNITS) if units != "1" else internal_units(units)


def to_rad_per_s_factor(units: str) -> float:
    """rad/s per rate unit (for Kalibr's parameters)."""
    if units == "1":
        raise InvalidArgumentError("to_kalibr() needs an angular rate unit ('deg/h', 'deg/s' or 'rad/s'), not '1'")
    return _TO_DEG_PER_H[units] / 3600.0 * math.pi / 180.0
