"""The p_v validation study (``wecviz validate``): sm-mbe vs ms-mbe vs ms on random designs.

N random feasible 5-WEC designs over the full plant (R, AR), control (per-device B_pto,
K_pto) and layout space (device 0 at the origin, the others uniform in the layout box,
centres at least 2R + 10 m apart). For each design the lifetime p_v at a site is computed
by ``sm-mbe`` (all designs, one batch), ``ms-mbe`` and ``ms`` (subsets, one Dask task per
design). Three error distributions are reported: sm-mbe vs ms-mbe (the surrogate error),
ms-mbe vs ms (the MBE truncation error) and sm-mbe vs ms (the total).

The study runs on the surrogates' training frequency grid (64 points): there the spline
interpolation of the surrogate is the identity, so the comparison isolates the network
error; the interpolation to the evaluator's 200-point grid is validated separately against
MS (tests/test_surrogate.py). Results are appended to ``work/results.jsonl`` as they
arrive (resumable); the summary goes to ``out/summary.json`` and ``out/designs.csv``.
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wecviz.cluster import open_client
from wecviz.conventions import Environment
from wecviz.design import PAPER_BOUNDS, DesignBounds, FarmDesign
from wecviz.evaluate import FarmEvaluator
from wecviz.files import atomic_path, save_figure, write_text_atomic
from wecviz.hydro.cylinder import Truncation, isolated_coefficients
from wecviz.hydro.mbe import PairTerms
from wecviz.hydro.providers import MBEProvider, get_provider
from wecviz.hydro.surrogate import load_default_terms, load_models
from wecviz.learn.space import DOMAIN
from wecviz.learn.training_data import OMEGA_TRAIN, PlantTask, solve_task
from wecviz.resources import data_path
from wecviz.sites import load_site
from wecviz.waves import wavenumber

COMPARISONS = (("sm-mbe", "ms-mbe"), ("ms-mbe", "ms"), ("sm-mbe", "ms"))
"""(method, reference) pairs of the error report."""
SUMMARY_DIR: Path = data_path("validation")
"""Default summary folder: the shipped ``data/validation`` that the dashboard's Validation tab reads."""


# --- designs ------------------------------------------------------------------------------------


def random_designs(n: int, seed: int = 0, n_devices: int = 5, bounds: DesignBounds = PAPER_BOUNDS,
                   max_tries: int = 10000) -> list[FarmDesign]:
    """``n`` random feasible designs (deterministic for a seed); see the module docstring."""
    rng = np.random.default_rng(seed)
    designs: list[FarmDesign] = []
    xr, yr = bounds.x_range(n_devices), bounds.y_range(n_devices)
    while len(designs) < n:
        R, D = DOMAIN.plant_from_unit(rng.random((1, 2)))
        R, D = float(R[0]), float(D[0])
        smin = bounds.min_spacing(R)
        pts = [(0.0, 0.0)]
        for _ in range(max_tries):
            p = (rng.uniform(*xr), rng.uniform(*yr))
            if all(math.hypot(p[0] - q[0], p[1] - q[1]) >= smin for q in pts):
                pts.append(p)
                if len(pts) == n_devices:
                    break
        if len(pts) < n_devices:
            continue
        d = FarmDesign(radius=R, draft=D, x=tuple(p[0] for p in pts), y=tuple(p[1] for p in pts),
                       pto_damping=tuple(rng.uniform(*bounds.pto_damping, n_devices)),
                       pto_stiffness=tuple(rng.uniform(*bounds.pto_stiffness, n_devices)))
        if d.is_feasible(bounds):
            designs.append(d)
    return designs


# --- exact MS-MBE terms through the sample path (single-body operators solved once) ------------


class ExactMBETerms:
    """MS one- and two-body terms (an :class:`~wecviz.hydro.mbe.MBETerms`), one plant per call.

    Numerically the same as :class:`wecviz.hydro.mbe.MSTerms` (same automatic truncation per
    pair gap), but the single-body operators of a plant are computed once and restricted
    exactly for every gap (:func:`wecviz.learn.training_data.solve_task`), which is what makes a
    validation design cost one plant solve instead of one per distinct gap.
    """

    name = "ms-mbe"

    def __init__(self, env: Environment = Environment(), truncation: dict[str, int] | None = None):
        self.env = env
        self.truncation = truncation
        self._env_d = {"rho": env.rho, "g": env.g, "depth": env.depth}

    def single(self, radius: Any, draft: Any, omega: Any) -> tuple[NDArray, NDArray, NDArray]:
        trunc = Truncation(**self.truncation) if self.truncation else None
        out = [isolated_coefficients(float(r), float(d), np.asarray(omega, float), self.env, trunc)
               for r, d in zip(np.atleast_1d(radius), np.atleast_1d(draft))]
        return tuple(np.stack([o[i] for o in out]) for i in range(3))  # type: ignore[return-value]

    def pair(self, radius: Any, draft: Any, distance: Any, psi: Any, omega: Any) -> Any:
        w = np.asarray(omega, float)
        radius, draft = np.atleast_1d(np.asarray(radius, float)), np.atleast_1d(np.asarray(draft, float))
        distance, psi = np.atleast_2d(np.asarray(distance, float)), np.atleast_2d(np.asarray(psi, float))
        P, K = distance.shape
        names = ("a_self", "a_cross", "b_self", "b_cross")
        out = {n: np.empty((P, K, w.size)) for n in names}
        f = np.empty((P, K, w.size), dtype=complex)
        for p in range(P):
            Ls = np.unique(np.round(distance[p], 9))
            folded = np.abs(np.remainder(psi[p] + math.pi, 2 * math.pi) - math.pi)
            angles = np.unique(np.round(folded, 12))
            task = PlantTask(0, float(radius[p]), float(draft[p]), tuple(Ls), tuple(angles), "validation")
            rec = solve_task(task.to_dict(), w, self._env_d, self.truncation)
            for j in range(K):
                i = int(np.argmin(np.abs(rec["distance"] - distance[p, j])))
                a = int(np.argmin(np.abs(rec["psi"][i] - folded[j])))
                for n in names:
                    out[n][p, j] = rec[n][i]
                f[p, j] = rec["f_self"][i, a]
        return PairTerms(f_self=f, **out)


# --- per-design evaluation (runs on a worker) --------------------------------------------------

_EVALUATORS: dict[tuple, Any] = {}


def _evaluator(method: str, site_id: str, omega: NDArray, models: str | None) -> Any:
    key = (method, site_id, omega.tobytes(), models)
    ev = _EVALUATORS.get(key)
    if ev is None:
        site = load_site(site_id)
        if method == "ms-mbe":
            provider = MBEProvider(ExactMBETerms(), "ms-mbe")
        elif method == "sm-mbe":
            provider = MBEProvider(load_default_terms(directory=models), "sm-mbe")
        else:
            provider = get_provider(method)
        ev = FarmEvaluator(site, provider=provider, omega=omega)
        _EVALUATORS[key] = ev
    return ev


def design_arrays(designs: list[FarmDesign]) -> tuple[NDArray, ...]:
    """(radius, draft, x, y, pto_damping, pto_stiffness) of the designs, stacked: (P,), (P,), (P, n) x 4."""
    return (np.array([d.radius for d in designs]), np.array([d.draft for d in designs]),
            np.array([d.x for d in designs]), np.array([d.y for d in designs]),
            np.array([d.pto_damping for d in designs]), np.array([d.pto_stiffness for d in designs]))


def evaluate_design(index: int, design_json: str, method: str, site_id: str, omega: list[float],
                    models: str | None = None) -> dict[str, Any]:
    """p_v (kW/m^3) of one design by ``method`` ("ms" or "ms-mbe"); a record for results.jsonl."""
    t0 = time.perf_counter()
    d = FarmDesign.from_json(design_json)
    ev = _evaluator(method, site_id, np.asarray(omega, float), models)
    m = ev.evaluate_population(*design_arrays([d]))
    return {"index": index, "method": method, "p_v_kw_per_m3": float(m.p_v_kw_per_m3[0]),
            "q_factor": float(m.q_factor[0]), "seconds": time.perf_counter() - t0}


# --- the study ----------------------------------------------------------------------------------


def error_stats(values: NDArray, reference: NDArray) -> dict[str, float]:
    """|relative error| statistics of ``values`` against ``reference`` (designs with p_v_ref > 0)."""
    v, r = np.asarray(values, float), np.asarray(reference, float)
    ok = np.isfinite(v) & np.isfinite(r) & (np.abs(r) > 0)
    rel = np.abs(v[ok] - r[ok]) / np.abs(r[ok])
    if rel.size == 0:
        return {"n": 0}
    return {"n": int(rel.size), "median": float(np.median(rel)), "p95": float(np.percentile(rel, 95)),
            "p99": float(np.percentile(rel, 99)), "max": float(rel.max()), "mean": float(rel.mean()),
            "worst_index": int(np.flatnonzero(ok)[np.argmax(rel)])}


def design_features(designs: list[FarmDesign], site_id: str, env: Environment = Environment()) -> dict[str, NDArray]:
    """Per-design R (m), AR, min spacing (m) and k0 R at the site's energy-weighted mean frequency."""
    site = load_site(site_id)
    w = np.asarray(OMEGA_TRAIN)
    W = np.asarray(site.lifetime_weights(w), float)
    w_mean = float(np.sum(W * w) / np.sum(W)) if np.sum(W) > 0 else 0.8
    k0 = float(wavenumber(w_mean, env.depth, env.g))
    R = np.array([d.radius for d in designs])
    spacing = []
    for d in designs:
        xy = np.column_stack([d.x, d.y])
        dd = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        spacing.append(float(np.min(dd[np.triu_indices(len(d.x), 1)])))
    return {"radius": R, "aspect_ratio": np.array([d.aspect_ratio for d in designs]),
            "min_spacing": np.array(spacing), "k0R": k0 * R, "omega_mean": np.full(R.size, w_mean)}


def _binned(values: NDArray, rel: NDArray, edges: list[float]) -> list[dict[str, float]]:
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (values >= lo) & (values < hi) & np.isfinite(rel)
        if m.any():
            out.append({"lo": lo, "hi": hi, "n": int(m.sum()), "median": float(np.median(rel[m])),
                        "p95": float(np.percentile(rel[m], 95)), "max": float(rel[m].max())})
    return out


def run_validation(n_samples: int, ms_mbe_samples: int, ms_samples: int, site_id: str = "N46229", seed: int = 7,
                   work: Path = Path("work-cache/validate"), out: Path | None = SUMMARY_DIR,
                   plots: Path | None = None, scheduler: str | None = None, n_workers: int = 2,
                   progress: bool = True, models: str | None = None, omega: NDArray = OMEGA_TRAIN,
                   log: Callable[[str], None] = print, deadline: float | None = None,
                   summary_only: bool = False) -> dict[str, Any]:
    """Run (or resume) the surrogate validation against MS-MBE and MS, write the summary; returns it.

    ``summary_only``: run no new MS evaluation, summarise the results already on disk.
    """
    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    designs = random_designs(n_samples, seed)
    arrays = design_arrays(designs)
    p_v = {"sm-mbe": np.full(n_samples, np.nan), "ms-mbe": np.full(n_samples, np.nan),
           "ms": np.full(n_samples, np.nan)}
    results = work / f"results_{site_id}_seed{seed}.jsonl"
    seconds: dict[str, list[float]] = {"ms-mbe": [], "ms": []}
    if results.exists():
        for line in results.read_text().splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:  # the torn last record of a killed run: that design is redone
                continue
            if r["index"] < n_samples:
                p_v[r["method"]][r["index"]] = r["p_v_kw_per_m3"]
                seconds[r["method"]].append(r["seconds"])
    todo = [(i, m) for m, n in (("ms-mbe", ms_mbe_samples), ("ms", ms_samples)) for i in range(min(n, n_samples))
            if not np.isfinite(p_v[m][i])]
    todo.sort(key=lambda t: (t[0], t[1] != "ms-mbe"))
    if todo and not summary_only:
        from distributed import as_completed
        from distributed.utils import TimeoutError as DaskTimeout

        client = open_client(scheduler, n_workers)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), desc="validation (MS)", unit="run")
        futs = [client.submit(evaluate_design, i, designs[i].to_json(indent=None), m, site_id,
                              [float(v) for v in omega], models, pure=False) for i, m in todo]
        timeout = None if deadline is None else max(1.0, deadline - time.time())
        try:
            with open(results, "a") as fh:
                try:
                    for fut in as_completed(futs, timeout=timeout):
                        r = fut.result()
                        fh.write(json.dumps(r) + "\n")
                        fh.flush()
                        p_v[r["method"]][r["index"]] = r["p_v_kw_per_m3"]
                        seconds[r["method"]].append(r["seconds"])
                        if bar is not None:
                            bar.update(1)
                except (TimeoutError, DaskTimeout):
                    log("validation: deadline reached; results so far are kept (rerun to resume)")
        finally:
            for f in futs:
                f.cancel()
            if bar is not None:
                bar.close()
            cluster = getattr(client, "cluster", None)
            client.close()
            if cluster is not None:
                cluster.close()
    t_sm, p_std = None, None
    try:
        t0 = time.perf_counter()
        sm = _evaluator("sm-mbe", site_id, np.asarray(omega, float), models).evaluate_population(*arrays)
        t_sm = time.perf_counter() - t0
        p_v["sm-mbe"] = np.asarray(sm.p_v_kw_per_m3, float)
        p_std = None if sm.p_v_std_kw_per_m3 is None else np.asarray(sm.p_v_std_kw_per_m3, float)
    except Exception as exc:  # noqa: BLE001 - e.g. no trained models yet: the MS results are still kept
        log(f"validation: sm-mbe not evaluated ({exc})")
    feats = design_features(designs, site_id)
    errors = {f"{a}_vs_{b}": error_stats(p_v[a], p_v[b]) for a, b in COMPARISONS}
    rel_sm = np.abs(p_v["sm-mbe"] - p_v["ms-mbe"]) / np.abs(p_v["ms-mbe"])
    rel_mbe = np.abs(p_v["ms-mbe"] - p_v["ms"]) / np.abs(p_v["ms"])
    maps = {}
    for name, rel in (("sm-mbe_vs_ms-mbe", rel_sm), ("ms-mbe_vs_ms", rel_mbe)):
        maps[name] = {"radius_m": _binned(feats["radius"], rel, [0.5, 1, 2, 4, 7, 10.01]),
                      "k0R": _binned(feats["k0R"], rel, [0, 0.05, 0.1, 0.2, 0.4, 0.8, 2.0]),
                      "min_spacing_m": _binned(feats["min_spacing"], rel, [0, 20, 40, 80, 160, 400])}
    manifest = {}
    try:
        manifest = load_models(models).manifest
    except Exception as exc:  # noqa: BLE001 - the summary still reports p_v errors
        log(f"validation: could not read the surrogate manifest ({exc})")
    summary = {
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "site": site_id, "seed": seed, "omega": {"points": len(omega), "min": float(omega[0]),
                                                 "max": float(omega[-1]), "note": "surrogate training grid"},
        "n_designs": {m: int(np.isfinite(v).sum()) for m, v in p_v.items()},
        "errors": errors,
        "error_maps": maps,
        "timing_s": {"sm-mbe_all_designs": t_sm,
                     "ms-mbe_per_design_median": float(np.median(seconds["ms-mbe"])) if seconds["ms-mbe"] else None,
                     "ms_per_design_median": float(np.median(seconds["ms"])) if seconds["ms"] else None},
        "p_v_std_median_rel": (float(np.nanmedian(p_std / np.abs(p_v["sm-mbe"]))) if p_std is not None else None),
        "spread_vs_error": _spread_vs_error(p_v, p_std),
        "heldout_coefficients": manifest.get("heldout", {}).get("errors"),
        "models": {"date": manifest.get("date"), "training_data": manifest.get("training_data")},
    }
    rows = []
    for i, d in enumerate(designs):
        rows.append({"index": i, "radius_m": d.radius, "draft_m": d.draft, "aspect_ratio": d.aspect_ratio,
                     "min_spacing_m": feats["min_spacing"][i], "k0R": feats["k0R"][i],
                     "p_v_sm_mbe": p_v["sm-mbe"][i], "p_v_sm_mbe_std": None if p_std is None else p_std[i],
                     "p_v_ms_mbe": p_v["ms-mbe"][i], "p_v_ms": p_v["ms"][i]})
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out / "summary.json", json.dumps(summary, indent=2, default=_json_default) + "\n")
        with atomic_path(out / "designs.csv") as tmp, open(tmp, "w", newline="") as fh:
            wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
            wr.writeheader()
            for r in rows:
                wr.writerow({k: ("" if v is None or (isinstance(v, float) and not np.isfinite(v)) else
                                 (f"{v:.6g}" if isinstance(v, float) else v)) for k, v in r.items()})
        full = [i for i in range(n_samples) if all(np.isfinite(p_v[m][i]) for m in p_v)]
        record = {"site": site_id, "seed": seed, "date": summary["date"], "units": "p_v in kW/m^3",
                  "note": "designs evaluated by all three methods (dashboard Validation tab)",
                  "designs": [{"index": i, "radius_m": designs[i].radius, "draft_m": designs[i].draft,
                               "min_spacing_m": float(feats["min_spacing"][i]), "k0R": float(feats["k0R"][i]),
                               "sm-mbe": float(p_v["sm-mbe"][i]), "ms-mbe": float(p_v["ms-mbe"][i]),
                               "ms": float(p_v["ms"][i])} for i in full]}
        write_text_atomic(out / "pv_by_design.json", json.dumps(record, indent=1) + "\n")
    if plots is not None:
        write_plots(p_v, Path(plots))
    return summary


def shipped_validation_errors(terms: Any, directory: Path = SUMMARY_DIR) -> dict[str, dict[str, float]]:
    """p_v errors of other sm-mbe terms (e.g. the distilled students) on the shipped validation designs.

    Regenerates the designs of ``directory``'s summary (its seed and count; checked against the
    radius and draft in ``designs.csv``), evaluates them with ``terms`` (committee mean, no spread)
    on the surrogate training grid the summary used, and compares with the recorded ms-mbe and ms
    p_v. Returns :func:`error_stats` for ``vs_ms-mbe`` and ``vs_ms``.
    """
    summary = json.loads((Path(directory) / "summary.json").read_text())
    with open(Path(directory) / "designs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    designs = random_designs(len(rows), int(summary["seed"]))
    recorded = np.array([[float(r["radius_m"]), float(r["draft_m"])] for r in rows])
    if not np.allclose(recorded, [[d.radius, d.draft] for d in designs], rtol=1e-5):
        raise ValueError(f"{directory}: designs.csv does not hold random_designs({len(rows)}, seed={summary['seed']})")
    if int(summary["omega"]["points"]) != OMEGA_TRAIN.size:
        raise ValueError(f"{directory}: the summary's grid has {summary['omega']['points']} points, not the "
                         f"training grid's {OMEGA_TRAIN.size}")
    ev = FarmEvaluator(load_site(summary["site"]), provider=MBEProvider(terms, "sm-mbe", spread=False), omega=OMEGA_TRAIN)
    p_v = ev.evaluate_population(*design_arrays(designs)).p_v_kw_per_m3
    reference = {m: np.array([float(r[f"p_v_{m.replace('-', '_')}"] or "nan") for r in rows]) for m in ("ms-mbe", "ms")}
    return {f"vs_{m}": error_stats(p_v, ref) for m, ref in reference.items()}


def _spread_vs_error(p_v: dict[str, NDArray], p_std: NDArray | None) -> dict[str, float] | None:
    """How often the sm-mbe error vs ms-mbe lies within 1 and 2 committee standard deviations."""
    if p_std is None:
        return None
    ok = np.isfinite(p_v["ms-mbe"]) & np.isfinite(p_v["sm-mbe"]) & (p_std > 0)
    if not ok.any():
        return None
    z = np.abs(p_v["sm-mbe"][ok] - p_v["ms-mbe"][ok]) / p_std[ok]
    return {"n": int(ok.sum()), "within_1_std": float(np.mean(z <= 1)), "within_2_std": float(np.mean(z <= 2)),
            "median_error_over_std": float(np.median(z))}


def _json_default(v: Any) -> Any:
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    raise TypeError(type(v))


def write_plots(p_v: dict[str, NDArray], directory: Path) -> list[Path]:
    """Error histogram + parity plot: PNG (matplotlib) and interactive HTML (HoloViews/Bokeh)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory.mkdir(parents=True, exist_ok=True)
    written = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for a, b in COMPARISONS:
        ok = np.isfinite(p_v[a]) & np.isfinite(p_v[b]) & (np.abs(p_v[b]) > 0)
        if ok.sum() < 2:
            continue
        rel = np.abs(p_v[a][ok] - p_v[b][ok]) / np.abs(p_v[b][ok])
        axes[0].hist(np.log10(np.maximum(rel, 1e-8)), bins=30, histtype="step", label=f"{a} vs {b} (n={ok.sum()})")
        axes[1].loglog(p_v[b][ok], p_v[a][ok], ".", ms=3, label=f"{a} vs {b}")
    axes[0].set_xlabel("log10 |relative error of p_v|")
    axes[0].set_ylabel("designs")
    axes[0].legend(fontsize=8)
    lim = [np.nanmin([np.nanmin(v[v > 0]) for v in p_v.values() if np.any(v > 0)]),
           np.nanmax([np.nanmax(v) for v in p_v.values() if np.any(np.isfinite(v))])]
    axes[1].plot(lim, lim, "k-", lw=0.8)
    axes[1].set_xlabel("reference p_v (kW/m^3)")
    axes[1].set_ylabel("p_v (kW/m^3)")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    png = directory / "validation.png"
    save_figure(fig, png, dpi=120)
    plt.close(fig)
    written.append(png)
    try:
        import holoviews as hv

        hv.extension("bokeh", logo=False)
        items = []
        for a, b in COMPARISONS:
            ok = np.isfinite(p_v[a]) & np.isfinite(p_v[b]) & (p_v[b] > 0) & (p_v[a] > 0)
            if ok.sum() < 2:
                continue
            rel = np.log10(np.maximum(np.abs(p_v[a][ok] - p_v[b][ok]) / np.abs(p_v[b][ok]), 1e-8))
            freq, edges = np.histogram(rel, bins=30)
            items.append(hv.Histogram((edges, freq), kdims=["log10 |rel err|"], label=f"{a} vs {b}").opts(alpha=0.5))
            items.append(hv.Scatter((p_v[b][ok], p_v[a][ok]), kdims=["reference p_v (kW/m3)"], vdims=["p_v (kW/m3)"],
                                    label=f"{a} vs {b}").opts(logx=True, logy=True, size=4, tools=["hover"]))
        if items:
            hists = hv.Overlay([i for i in items if isinstance(i, hv.Histogram)])
            scats = hv.Overlay([i for i in items if isinstance(i, hv.Scatter)])
            html = directory / "validation.html"
            hv.save((hists.opts(width=520, height=380, title="p_v error histogram")
                     + scats.opts(width=520, height=380, title="parity")), html, backend="bokeh")
            written.append(html)
    except Exception as exc:  # noqa: BLE001 - the PNG is still written
        print(f"validation: HTML plot skipped ({exc})")
    return written


__all__ = [
    "COMPARISONS",
    "ExactMBETerms",
    "design_arrays",
    "error_stats",
    "evaluate_design",
    "random_designs",
    "run_validation",
    "write_plots",
]


def markdown_report(summary: dict[str, Any]) -> str:
    """Markdown tables of a study summary (for docs/validation.md)."""
    lines = [f"Site {summary['site']}, seed {summary['seed']}, {summary['omega']['points']} frequencies "
             f"({summary['omega']['note']}); designs evaluated: "
             + ", ".join(f"{k} {v}" for k, v in summary["n_designs"].items()) + f" (run {summary['date']}).", "",
             "| comparison | n | median | 95th | 99th | worst |", "|---|---|---|---|---|---|"]
    for name, e in summary["errors"].items():
        if e.get("n"):
            lines.append(f"| {name.replace('_vs_', ' vs ')} | {e['n']} | {100 * e['median']:.3g} % | "
                         f"{100 * e['p95']:.3g} % | {100 * e['p99']:.3g} % | {100 * e['max']:.3g} % |")
    for name, maps in summary.get("error_maps", {}).items():
        for key, rows in maps.items():
            if not rows:
                continue
            lines += ["", f"{name.replace('_vs_', ' vs ')}, |relative error of p_v| by {key}:", "",
                      "| bin | n | median | 95th | worst |", "|---|---|---|---|---|"]
            for r in rows:
                lines.append(f"| [{r['lo']:g}, {r['hi']:g}) | {r['n']} | {100 * r['median']:.3g} % | "
                             f"{100 * r['p95']:.3g} % | {100 * r['max']:.3g} % |")
    sv = summary.get("spread_vs_error")
    if sv:
        lines += ["", f"Committee spread as an error bar (sm-mbe vs ms-mbe, n = {sv['n']}): the error is within "
                      f"1 std for {100 * sv['within_1_std']:.0f} % and within 2 std for "
                      f"{100 * sv['within_2_std']:.0f} % of the designs (median |error|/std "
                      f"{sv['median_error_over_std']:.2f})."]
    t = summary.get("timing_s", {})
    lines += ["", f"Timing here: sm-mbe for all {summary['n_designs']['sm-mbe']} designs "
                  f"{t.get('sm-mbe_all_designs') or float('nan'):.2f} s (one batch, including p_v of each of the 5 "
                  "committee members for the spread, on the loaded machine); per design (one worker) ms-mbe "
                  f"{t.get('ms-mbe_per_design_median') or float('nan'):.1f} s, ms "
                  f"{t.get('ms_per_design_median') or float('nan'):.1f} s (median)."]
    return "\n".join(lines) + "\n"
