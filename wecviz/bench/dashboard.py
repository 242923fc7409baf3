"""``wecviz bench dashboard``: server-side cost of a drag (no browser), 5 WECs, sm-mbe.

The dashboard (Panel, HoloViews, Bokeh, param) is imported inside the section function, so
the rest of ``wecviz bench`` runs without those packages installed.
"""

from __future__ import annotations

import time

import numpy as np

from wecviz.hydro._threads import set_torch_threads

TEXT = ("Target: <= 150 ms server-side for a drag with sm-mbe. The callback is dominated by "
        "`FarmEvaluator.evaluate` (sm-mbe mean plus committee members for the spread); the "
        "dashboard's own work is the difference between the rows. Browser round trip and the "
        "10-session load test: see docs/dashboard.md.")


def bench_dashboard(quick: bool = False) -> dict:
    """Median of 9 drags (quick: 2) of one WEC in a 5-WEC session."""
    n = 2 if quick else 9
    r = drag_times(n)
    note = f"median of {n}, {r['method']}, 5 WECs, NAWC24 hist"
    return {"rows": [
        {"name": "drag -> metrics + all Layout-tab views (server callback)", "value": r["full_ms"],
         "unit": "ms", "note": note},
        {"name": "drag -> metrics (FarmModel.set_positions)", "value": r["model_ms"], "unit": "ms", "note": note},
        {"name": "of which FarmEvaluator.evaluate", "value": r["evaluate_ms"], "unit": "ms", "note": note},
    ], "text": TEXT}


def drag_times(n: int = 9) -> dict[str, float]:
    """Median times (ms) of ``n`` drags: the full server callback, the model alone, the evaluation alone."""
    from wecviz.dashboard import backend  # optional dependencies: this section only
    from wecviz.dashboard.session import DashboardSession

    set_torch_threads(1)  # as app.py does for the server process
    method = "sm-mbe" if backend.surrogate_available() else "ms-mbe"
    s = DashboardSession(method=method, auto_exact=False, evaluation="sync")
    s.template()
    m = s.model
    ev = m.evaluator()
    full, model_only, evaluate = [], [], []
    for k in range(n):
        xs, ys = list(m.x), list(m.y)
        xs[4], ys[4] = 70.0 + 4.0 * k, -40.0 - 3.0 * k
        t0 = time.perf_counter()
        s.layout.layout_map.drop(xs, ys)  # map source -> model -> metrics -> every Layout-tab view
        full.append(time.perf_counter() - t0)
        xs[4] += 1.0
        t0 = time.perf_counter()
        m.set_positions(xs, ys)  # the model alone (violations + evaluation + params)
        model_only.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        ev.evaluate(m.design)
        evaluate.append(time.perf_counter() - t0)
    s.close()
    return {"method": method, "full_ms": 1e3 * float(np.median(full)), "model_ms": 1e3 * float(np.median(model_only)),
            "evaluate_ms": 1e3 * float(np.median(evaluate))}
