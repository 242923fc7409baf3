"""``wecviz bench dashboard``: server-side cost of a drag (no browser), 5 and 50 WECs, sm-mbe.

The dashboard (Panel, HoloViews, Bokeh, param) is loaded inside the section function
(:func:`wecviz.optional.load`), so the rest of ``wecviz bench`` runs without those packages installed.
"""

from __future__ import annotations

import time

import numpy as np

from wecviz import optional
from wecviz.hydro._threads import set_torch_threads

TEXT = ("Target: <= 150 ms server-side for a drag with sm-mbe. The callback is dominated by "
        "`FarmEvaluator.evaluate` (sm-mbe mean plus committee members for the spread at 5 WECs; the "
        "committee mean only at 50, as the dashboard does above 10 WECs); the "
        "dashboard's own work is the difference between the rows. Browser round trip and the "
        "10-session load test: see docs/dashboard.md.")


LARGE_FARM = 50
"""WECs of the large-farm rows (the dashboard's largest farm, on a grid)."""


def bench_dashboard(quick: bool = False) -> dict:
    """Median of 9 drags (quick: 2) of one WEC in a 5-WEC session and in a 50-WEC grid."""
    n = 2 if quick else 9
    rows = []
    for wecs in (5, LARGE_FARM):
        r = drag_times(n, wecs)
        note = f"median of {n}, {r['method']}, {wecs} WECs{' (grid)' if wecs != 5 else ''}, NAWC24 hist"
        suffix = "" if wecs == 5 else f", {wecs} WECs"
        rows += [
            {"name": f"drag -> metrics + all Layout-tab views (server callback){suffix}", "value": r["full_ms"],
             "unit": "ms", "note": note},
            {"name": f"drag -> metrics (FarmModel.set_positions){suffix}", "value": r["model_ms"], "unit": "ms",
             "note": note},
            {"name": f"of which FarmEvaluator.evaluate{suffix}", "value": r["evaluate_ms"], "unit": "ms", "note": note},
        ]
    return {"rows": rows, "text": TEXT}


def drag_times(n: int = 9, wecs: int = 5) -> dict[str, float]:
    """Median times (ms) of ``n`` drags: the full server callback, the model alone, the evaluation alone.

    5 WECs: the default near-symmetrical layout, WEC 4 dragged around (70, -40) m; other ``wecs``:
    the grid layout, its last WEC dragged to open water beside the grid (60 % of the box's half-width).
    """
    backend = optional.load("wecviz.dashboard.backend", "the dashboard benchmark section")
    session = optional.load("wecviz.dashboard.session", "the dashboard benchmark section")

    set_torch_threads(1)  # as app.py does for the server process
    method = "sm-mbe" if backend.surrogate_available() else "ms-mbe"
    s = session.DashboardSession(method=method, auto_exact=False, evaluation="sync")
    s.template()
    m = s.model
    if wecs != 5:
        m.n_wecs = wecs
        m.apply_layout("grid")
    moved, (x0, y0) = (4, (70.0, -40.0)) if wecs == 5 else (wecs - 1, (0.6 * backend.box_half_width(wecs), 0.0))
    ev = m.evaluator()
    full, model_only, evaluate = [], [], []
    for k in range(n):
        xs, ys = list(m.x), list(m.y)
        xs[moved], ys[moved] = x0 + 4.0 * k, y0 - 3.0 * k
        t0 = time.perf_counter()
        s.layout.layout_map.drop(xs, ys)  # map source -> model -> metrics -> every Layout-tab view
        full.append(time.perf_counter() - t0)
        xs[moved] += 1.0
        t0 = time.perf_counter()
        m.set_positions(xs, ys)  # the model alone (violations + evaluation + params)
        model_only.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        ev.evaluate(m.design)
        evaluate.append(time.perf_counter() - t0)
    if m.design is None or len(m.design.x) != wecs or m.message:
        raise RuntimeError(f"dashboard bench: the {wecs}-WEC drags were not accepted ({m.message or 'no design'})")
    s.close()
    return {"method": method, "full_ms": 1e3 * float(np.median(full)), "model_ms": 1e3 * float(np.median(model_only)),
            "evaluate_ms": 1e3 * float(np.median(evaluate))}
