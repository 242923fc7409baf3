"""Far-field continuation of the two-body terms beyond the surrogates' training range of distance.

Beyond a boundary centre distance L_b the pair terms are continued from their value at L_b by
the leading-order law of wave propagation between two bodies in the far field: the wave
radiated or scattered by one body reaches the other as an outgoing cylindrical wave
H0(k L) ~ sqrt(2 / (pi k L)) e^{i (k L - pi/4)}, so

==============  ======================================  ==========================================
family          term                                    law g(L)
==============  ======================================  ==========================================
``pair_cross``  A_pq, B_pq (q radiates, p feels it)     H0(k L)
``pair_self``   A_pp^(pq) - A1 (p -> q -> p)            H0(k L)^2
``pair_exc``    f_p^(pq) - F1 (incident -> q -> p)      e^{i k L cos psi} H0(k L)
==============  ======================================  ==========================================

and term(L) = term(L_b) g(L) / g(L_b) for L > L_b (continuous at L_b by construction). The
neglected parts are the next orders of the multiple-scattering series: for ``pair_exc`` mainly
the p -> q -> p double scattering, whose phase e^{2ikL} beats against e^{ikL(1 + cos psi)} at
high frequency (3-13 % of the correction at 1.5-3 L_b, against 0.02-0.9 % for the radiation
terms; docs/validation.md has the measured errors against exact pair solves).

H0 is evaluated from its Hankel asymptotic expansion (:data:`HANKEL_TERMS` terms), written
for numpy and torch alike so gradients flow through L; the series is only used at
k L >= k L_b (>= 5.2 for the shipped surrogates: 353 m at 0.3 rad/s in 50 m of water), where
its relative error is below 3e-5 (``tests/test_farfield.py`` checks it against scipy).
"""

from __future__ import annotations

import math
from typing import Any

HANKEL_TERMS = 7
"""Terms of the asymptotic series of H0 (the series is smallest near 7 terms at k L ~ 5)."""

FAMILY_LAWS = ("pair_self", "pair_cross", "pair_exc")


def _hankel_coefficients(n_terms: int = HANKEL_TERMS) -> list[float]:
    """a_j of H0(x) ~ sqrt(2/(pi x)) e^{i(x - pi/4)} sum_j (-i)^j a_j / x^j (order-0 Hankel series)."""
    a = [1.0]
    for j in range(1, n_terms):
        a.append(a[-1] * (2 * j - 1) ** 2 / (8.0 * j))
    return a


_A = _hankel_coefficients()


def hankel0_series(x: Any) -> tuple[Any, Any]:
    """(Re, Im) of S(x) = sum_j (-i)^j a_j / x^j with H0(x) = sqrt(2/(pi x)) e^{i(x - pi/4)} S(x).

    ``x`` > 0 (numpy array or torch tensor; plain arithmetic); accurate for x >= 5 (module docstring).
    """
    inv = 1.0 / x
    re, im = 0.0 * x + _A[0], 0.0 * x
    power = 1.0 + 0.0 * x
    for j in range(1, len(_A)):
        power = power * inv
        term = _A[j] * power
        if j % 4 == 1:
            im = im - term
        elif j % 4 == 2:
            re = re - term
        elif j % 4 == 3:
            im = im + term
        else:
            re = re + term
    return re, im


def hankel0(x: Any, xp: Any) -> tuple[Any, Any]:
    """(Re, Im) of H0^(1)(x) from the asymptotic series (x >= 5)."""
    sr, si = hankel0_series(x)
    amp = xp.sqrt(2.0 / (math.pi * x))
    c, s = xp.cos(x - math.pi / 4), xp.sin(x - math.pi / 4)
    return amp * (sr * c - si * s), amp * (sr * s + si * c)


def continuation(family: str, k: Any, distance: Any, boundary: Any, cos_psi: Any, xp: Any) -> tuple[Any, Any]:
    """(Re, Im) of g(L') / g(L_b) with L' = max(L, L_b): the far-field multiplier of a pair term.

    Exactly 1 for L <= L_b. ``k`` (nw,) rad/m, ``distance`` L and ``boundary`` L_b (m) and
    ``cos_psi`` broadcastable (..., 1); returns (..., nw).
    """
    if family not in FAMILY_LAWS:
        raise ValueError(f"family: unknown pair family {family!r}; choose one of {', '.join(FAMILY_LAWS)}")
    far = xp.maximum(distance, boundary)
    x, xb = k * far, k * boundary
    # H0(x)/H0(xb) = sqrt(xb/x) e^{i(x - xb)} S(x)/S(xb): the fast phase enters only as x - xb
    sr, si = hankel0_series(x)
    br, bi = hankel0_series(xb)
    den = br * br + bi * bi
    qr, qi = (sr * br + si * bi) / den, (si * br - sr * bi) / den
    amp = xp.sqrt(xb / x)
    phase = x - xb
    if family == "pair_self":  # round trip: the square of the one-way ratio
        qr, qi = qr * qr - qi * qi, 2.0 * qr * qi
        amp, phase = amp * amp, 2.0 * phase
    elif family == "pair_exc":  # the incident wave reaches q with e^{i k L cos psi}
        phase = phase + (x - xb) * cos_psi
    c, s = xp.cos(phase), xp.sin(phase)
    return amp * (qr * c - qi * s), amp * (qr * s + qi * c)


__all__ = ["FAMILY_LAWS", "HANKEL_TERMS", "continuation", "hankel0", "hankel0_series"]
