"""When the fast path (ms-mbe, sm-mbe) is trusted: an error estimate of p_v against MS.

The second-order MBE misses three-body and higher scattering, which accumulates with the
number of devices N and falls steeply with the spacing s. Measured on grid farms (R 3 m,
D 0.5 m, N46229, N = 5-40, pitch 20-80 m; ``wecviz.learn.truncation``, docs/validation.md),
the |relative error| of ms-mbe p_v against MS follows

    e_mbe(N, s/R) = C (N - 1)^a (s / R)^-b,   C = 0.045, a = 1.4, b = 2.9,

an upper envelope of every measured point with |error| >= 0.01 %, never below 0.01 % (a least-squares fit gives
C = 0.039; the measured points lie at 0.73-0.98 of the envelope). The surrogate adds its own error,
taken as the 95th percentile of the 5-device validation for the radius class growing like
sqrt(N / 5) (measured on the grid farms: |sm-mbe - ms-mbe| at most 0.85 of it). The verdict
trusts the fast path when the estimate is within ``tolerance``; outside the measured range
(N > 40, s/R outside [6.7, 26.7]) the estimate is extrapolated and says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MBE_COEFFICIENT, MBE_N_EXPONENT, MBE_SPACING_EXPONENT = 0.045, 1.4, 2.9
"""C, a, b of the truncation-error envelope (see the module docstring)."""

SURROGATE_P95_BY_RADIUS: tuple[tuple[float, float], ...] = (
    (1.0, 0.0008), (2.0, 0.0008), (4.0, 0.0021), (7.0, 0.0036), (math.inf, 0.0114))
"""(upper radius m, 95th percentile of |sm-mbe - ms-mbe| p_v error, 5 devices), docs/validation.md."""

MEASURED_N = (5, 40)
MEASURED_SPACING_OVER_R = (20.0 / 3.0, 80.0 / 3.0)
TRUNCATION_FLOOR = 1e-4
"""Smallest truncation estimate (0.01 %): below it the measured error changes sign and follows no law."""
DEFAULT_TOLERANCE = 0.01
"""Default accepted |relative p_v error| (1 %)."""


@dataclass(frozen=True)
class TrustVerdict:
    """Whether a fast-path p_v is trusted.

    Attributes:
        trusted: the estimate is within the tolerance.
        estimated_error: estimated |relative error| of p_v against MS (fraction).
        truncation_error, surrogate_error: its MBE and surrogate parts (fraction).
        extrapolated: N or s/R is outside the measured range.
        message: one line for the CLI and the dashboard badge.
    """

    trusted: bool
    estimated_error: float
    truncation_error: float
    surrogate_error: float
    extrapolated: bool
    message: str


def truncation_error(n: int, min_spacing_m: float, radius_m: float) -> float:
    """Estimated |relative error| of ms-mbe p_v against MS (fraction); 0 for one device."""
    _check(n, min_spacing_m, radius_m)
    if n == 1:
        return 0.0
    envelope = MBE_COEFFICIENT * (n - 1) ** MBE_N_EXPONENT * (min_spacing_m / radius_m) ** -MBE_SPACING_EXPONENT
    return max(envelope, TRUNCATION_FLOOR)


def surrogate_error(n: int, radius_m: float) -> float:
    """Estimated |relative error| of the surrogate terms in p_v (fraction)."""
    p95 = next(v for r_max, v in SURROGATE_P95_BY_RADIUS if radius_m < r_max)
    return p95 * math.sqrt(n / 5.0)


def fast_path_verdict(n: int, min_spacing_m: float, radius_m: float, method: str = "sm-mbe",
                      tolerance: float = DEFAULT_TOLERANCE) -> TrustVerdict:
    """Verdict on a fast-path p_v of an n-device farm with the given smallest centre spacing.

    Args:
        n: number of devices (>= 1).
        min_spacing_m: smallest centre-to-centre distance (m, > 2 radius_m; ignored for n = 1).
        radius_m: cylinder radius (m, > 0).
        method: "ms-mbe" or "sm-mbe" ("ms" is exact: always trusted).
        tolerance: accepted |relative error| of p_v (fraction, in (0, 1)).
    """
    if method not in ("ms", "ms-mbe", "sm-mbe"):
        raise ValueError(f"method: must be one of ms, ms-mbe, sm-mbe; got {method!r}")
    if not 0.0 < tolerance < 1.0:
        raise ValueError(f"tolerance: must be in (0, 1) (a fraction of p_v), got {tolerance}")
    if method == "ms":
        return TrustVerdict(True, 0.0, 0.0, 0.0, False, "exact MS")
    e_t = truncation_error(n, min_spacing_m, radius_m)
    e_s = surrogate_error(n, radius_m) if method == "sm-mbe" else 0.0
    estimate = e_t + e_s
    ratio = min_spacing_m / radius_m if n > 1 else MEASURED_SPACING_OVER_R[1]
    extrapolated = n > MEASURED_N[1] or not MEASURED_SPACING_OVER_R[0] <= ratio <= MEASURED_SPACING_OVER_R[1]
    trusted = estimate <= tolerance
    note = " (extrapolated beyond the measured N and spacing)" if extrapolated else ""
    verb = "trusted" if trusted else "check with MS"
    message = f"{method} {verb}: estimated p_v error {100 * estimate:.2f} % (tolerance {100 * tolerance:.2f} %){note}"
    return TrustVerdict(trusted, estimate, e_t, e_s, extrapolated, message)


def _check(n: int, min_spacing_m: float, radius_m: float) -> None:
    if int(n) != n or n < 1:
        raise ValueError(f"n: number of devices must be an integer >= 1, got {n}")
    if not radius_m > 0:
        raise ValueError(f"radius_m: must be > 0 m, got {radius_m}")
    if n > 1 and not min_spacing_m > 2 * radius_m:
        raise ValueError(f"min_spacing_m: must exceed 2 radius_m = {2 * radius_m:g} m (bodies overlap), "
                         f"got {min_spacing_m}")


__all__ = ["DEFAULT_TOLERANCE", "TrustVerdict", "fast_path_verdict", "surrogate_error", "truncation_error"]
