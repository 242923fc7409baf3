"""Graf addition theorem between two bodies: the separation (transfer) matrices of the exchange.

The waves scattered by body q, in its normalised partial-wave basis of
:mod:`wecviz.hydro.cylinder`, are re-expanded as incident waves about body p, using
overflow-safe scaled Bessel ratios. Used by both MS solvers: the direct solve in
:mod:`wecviz.hydro.interaction` and the iterative one in :mod:`wecviz.hydro.krylov`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import special

from wecviz.hydro._bessel import hankel_orders, kve_orders


def pair_transfer(
    k0: NDArray, kn: NDArray, radius: float, n_angular: int, dist: NDArray, angle: NDArray
) -> NDArray:
    """Transfer matrices t[w, pair, l, m, n] for the given pairs (emitter q -> receiver p).

    Args:
        k0: (nw,) propagating wavenumbers (rad/m).  kn: (nw, N_int) evanescent wavenumbers
            (rad/m) of the exchanged modes (N_int may be 0: propagating mode only).
        radius: a (m).  n_angular: M, orders -M..M.
        dist: (npair,) centre distances |x_p - x_q| (m).  angle: (npair,) direction of
            x_p - x_q (rad).

    Returns:
        (nw, npair, 2M+1, 2M+1, N_int+1) complex: entry [l, m, n] maps the normalised
        scattered coefficient (m, n) of q onto the incident coefficient (l, n) of p. The
        reverse pair follows by the parity (-1)^(m-l).
    """
    mmax, nx = n_angular, kn.shape[1]
    a = radius
    orders = np.arange(-mmax, mmax + 1)
    nu = orders[None, :] - orders[:, None]  # nu[l, m] = m - l
    k0 = k0[:, None]  # (nw, 1)
    L = dist[None, :]  # (1, npair)
    phase = np.exp(1j * nu[None, None] * angle[None, :, None, None])  # (1, np, l, m)
    # propagating: H_{m-l}(k0 L) / H_m(k0 a), with H_{-v} = (-1)^v H_v (orders by recurrence)
    h_l = np.moveaxis(hankel_orders(2 * mmax, k0 * L), 0, -1)  # (nw, np, 2M+1)
    sgn_nu = np.where(nu < 0, (-1.0) ** np.abs(nu), 1.0)
    h_nu = h_l[:, :, np.abs(nu)] * sgn_nu  # (nw, np, l, m)
    h_a = np.moveaxis(hankel_orders(mmax, k0[:, 0] * a), 0, -1)[:, np.abs(orders)]
    h_a = h_a * np.where(orders < 0, (-1.0) ** np.abs(orders), 1.0)  # (nw, m)
    t = np.empty((k0.shape[0], dist.size, orders.size, orders.size, nx + 1), dtype=complex)
    t[..., 0] = h_nu / h_a[:, None, None, :] * phase
    if nx:
        k_l = np.moveaxis(kve_orders(2 * mmax, kn[:, None, :] * L[:, :, None]), 0, -1)  # (nw, np, nx, 2M+1)
        i_a = special.ive(np.abs(orders)[None, None, :], (kn * a)[:, :, None])  # (nw, nx, 2M+1)
        k_a = np.moveaxis(kve_orders(mmax, kn * a), 0, -1)[:, :, np.abs(orders)]
        decay = np.exp(-kn[:, None, :] * (L[:, :, None] - 2.0 * a))  # (nw, np, nx)
        sign_l = (-1.0) ** np.abs(orders)  # (-1)^l
        # (nw, np, l, m, n)
        ev = k_l[:, :, :, np.abs(nu)]  # (nw, np, nx, l, m)
        ev = ev * (sign_l[:, None] * 1.0)[None, None, None]
        ev = ev * i_a[:, None, :, :, None] / k_a[:, None, :, None, :] * decay[..., None, None]
        t[..., 1:] = np.moveaxis(ev, 2, -1) * phase[..., None]
    return t
