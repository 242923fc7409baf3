"""The exact MS solve of one array on a Dask cluster: the frequency grid in chunks, one task each.

Frequencies are independent problems (:func:`wecviz.hydro.interaction.solve_array` solves them
one by one or in small stacks), so a long grid splits into contiguous chunks solved on the
cluster's workers and concatenated in order. The truncation orders are chosen once, on the whole
grid and the whole layout, and passed to every chunk, so the result equals the local solve's
(the workers run the same code on the same frequencies). Open the client with
:func:`wecviz.cluster.open_client`; the CLI's ``--scheduler`` does.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wecviz.conventions import Environment
from wecviz.hydro._threads import FrequencyProgress
from wecviz.hydro.cylinder import Truncation, _validate_body, _validate_omega, resolve_truncation
from wecviz.hydro.interaction import (
    HydroCoefficients,
    _validate_beta,
    _validate_layout,
    _validate_solver,
    smallest_gap,
    solve_array,
)
from wecviz.hydro.krylov import GMRES_TOL

CHUNKS_PER_THREAD = 2
"""Default chunks per worker thread of the cluster (a slow chunk then does not hold up the end)."""


def frequency_chunks(n_omega: int, chunks: int) -> list[slice]:
    """``chunks`` contiguous, nearly equal slices covering ``range(n_omega)`` (fewer when n_omega is smaller)."""
    if chunks < 1:
        raise ValueError(f"chunks must be >= 1, got {chunks}")
    bounds = np.linspace(0, n_omega, min(chunks, n_omega) + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]


def solve_array_on_cluster(
    client: Any,
    radius: float,
    draft: float,
    x: ArrayLike,
    y: ArrayLike,
    omega: ArrayLike,
    beta: float | ArrayLike = 0.0,
    env: Environment = Environment(),
    truncation: Truncation | None = None,
    solver: str = "auto",
    tol: float = GMRES_TOL,
    chunks: int | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> HydroCoefficients:
    """:func:`~wecviz.hydro.interaction.solve_array` with its frequency grid split over a Dask cluster.

    Args:
        client: a ``distributed.Client``.
        radius, draft, x, y, omega, beta, env, truncation, solver, tol: as for ``solve_array``
            (the same units and checks; the inputs are checked here, before anything is sent).
        chunks: number of frequency chunks (tasks); default :data:`CHUNKS_PER_THREAD` per worker thread.
        progress: ``progress(done, total)`` frequencies, called here (not on the workers) as each
            chunk comes back; if it raises, the chunks still pending are cancelled and the exception
            propagates.
    """
    _validate_body(radius, draft, env)
    w = _validate_omega(omega)
    xa, ya, dist = _validate_layout(radius, x, y)
    _validate_beta(beta)
    method = _validate_solver(solver, tol, xa.size)
    resolved = resolve_truncation(float(radius), float(draft), w, env, truncation, smallest_gap(float(radius), dist))
    if chunks is None:
        chunks = CHUNKS_PER_THREAD * max(1, sum(client.nthreads().values()))
    slices = frequency_chunks(w.size, chunks)
    futures = [client.submit(solve_array, float(radius), float(draft), xa, ya, w[sl], beta=beta, env=env,
                             truncation=resolved, solver=method, tol=tol, pure=False) for sl in slices]
    size = {f.key: sl.stop - sl.start for f, sl in zip(futures, slices)}
    counter = FrequencyProgress(progress, w.size)
    try:
        from distributed import as_completed

        for future in as_completed(futures):
            future.result()  # a failed chunk raises here, at once
            counter.advance(size[future.key])
        parts = [f.result() for f in futures]
    except BaseException:
        client.cancel(futures)
        raise
    first = parts[0]
    iterations = None if first.iterations is None else np.concatenate([p.iterations for p in parts])
    return HydroCoefficients(
        omega=w.copy(),
        added_mass=np.concatenate([p.added_mass for p in parts]),
        radiation_damping=np.concatenate([p.radiation_damping for p in parts]),
        excitation_force=np.concatenate([p.excitation_force for p in parts]),
        beta=first.beta, x=first.x, y=first.y, radius=first.radius, draft=first.draft, env=env,
        iterations=iterations,
    )
