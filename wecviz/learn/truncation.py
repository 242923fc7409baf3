"""MBE truncation error as a function of farm size: ms-mbe and sm-mbe p_v against MS on grid farms.

Grid farms of N identical cylinders (default R = 3 m, D = 0.5 m, the paper's fixed control
B_pto = 5e5 N s/m, K_pto = -5e3 N/m, beta = 0) at a given pitch, on the surrogates' 64-point
training grid and, for a subset, on the evaluator's 200-point grid (to show that the grid does
not change the relative error). The exact results (``ms``, ``ms-mbe``) are slow (MS grows like
N^2.8) and are written to a JSON file after every case, so an interrupted run resumes; ``sm-mbe``
is recomputed in the summary (milliseconds).

Run: ``python -m wecviz.learn.truncation [--out data/validation/mbe_truncation.json]``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wecviz.conventions import default_omega
from wecviz.evaluate import FarmEvaluator
from wecviz.files import write_text_atomic
from wecviz.hydro.providers import MBEProvider, get_provider
from wecviz.learn.training_data import OMEGA_TRAIN
from wecviz.learn.validation import ExactMBETerms
from wecviz.sites import load_site

DEFAULT_OUT = Path(__file__).resolve().parents[2] / "data" / "validation" / "mbe_truncation.json"
RADIUS_M, DRAFT_M, PTO_DAMPING, PTO_STIFFNESS = 3.0, 0.5, 5.0e5, -5.0e3
SITE = "N46229"

CASES: tuple[tuple[int, float, int], ...] = (
    # (N, pitch m, frequencies): cheap ones first, the 200-point grid checks, then N = 40
    *((n, pitch, 64) for pitch in (20.0, 40.0) for n in (5, 10, 20)),
    *((n, pitch, 200) for pitch in (20.0, 40.0) for n in (5, 10)),
    (20, 20.0, 200),
    (40, 20.0, 64), (40, 40.0, 64),
    *((n, 80.0, 64) for n in (5, 10, 20, 40)),
)
"""Measured cases, in run order."""


def grid_layout(n: int, pitch: float) -> tuple[NDArray, NDArray]:
    """x, y (m) of a near-square grid: floor(sqrt n) rows along y, filled row by row along x."""
    if n < 1 or pitch <= 0:
        raise ValueError(f"grid: n must be >= 1 and pitch > 0 m, got n={n}, pitch={pitch}")
    rows = max(1, math.isqrt(n))
    cols = math.ceil(n / rows)
    idx = np.arange(n)
    return (idx % cols) * pitch, (idx // cols) * pitch


def omega_grid(points: int) -> NDArray:
    """The 64-point training grid or the evaluator's default uniform grid of ``points``."""
    return np.asarray(OMEGA_TRAIN, float) if points == len(OMEGA_TRAIN) else default_omega(points)


def _evaluator(method: str, omega: NDArray) -> Any:
    provider = MBEProvider(ExactMBETerms(), "ms-mbe") if method == "ms-mbe" else get_provider(method)
    return FarmEvaluator(load_site(SITE), provider=provider, omega=omega)


def p_v(method: str, n: int, pitch: float, points: int) -> float:
    """Lifetime p_v (kW/m^3) of the grid farm by ``method``."""
    x, y = grid_layout(n, pitch)
    ev = _evaluator(method, omega_grid(points))
    m = ev.evaluate_population([RADIUS_M], [DRAFT_M], x[None], y[None], np.full((1, n), PTO_DAMPING),
                               np.full((1, n), PTO_STIFFNESS))
    return float(m.p_v_kw_per_m3[0])


def _key(method: str, n: int, pitch: float, points: int) -> str:
    return f"{method}|{n}|{pitch:g}|{points}"


def measure(out: Path = DEFAULT_OUT, cases: tuple[tuple[int, float, int], ...] = CASES) -> dict[str, Any]:
    """Run every missing (ms, ms-mbe) case, saving the JSON after each one (resumable)."""
    data: dict[str, Any] = json.loads(out.read_text()) if out.exists() else {}
    records = data.setdefault("records", {})
    data.update({"site": SITE, "radius_m": RADIUS_M, "draft_m": DRAFT_M, "pto_damping": PTO_DAMPING,
                 "pto_stiffness": PTO_STIFFNESS, "beta": 0.0, "layout": "grid_layout (wecviz.learn.truncation)"})
    for n, pitch, points in cases:
        for method in ("ms-mbe", "ms"):
            key = _key(method, n, pitch, points)
            if key in records:
                continue
            t0 = time.perf_counter()
            value = p_v(method, n, pitch, points)
            records[key] = {"method": method, "n": n, "pitch_m": pitch, "omega_points": points,
                            "p_v_kw_per_m3": value, "seconds": round(time.perf_counter() - t0, 2),
                            "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
            write_text_atomic(out, json.dumps(data, indent=1) + "\n")
            print(key, value, records[key]["seconds"], "s", flush=True)
    return data


def table(data: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per measured (N, pitch, grid): p_v by every method and the relative errors against MS.

    sm-mbe is evaluated here (current models and inference path).
    """
    records = data["records"]
    rows = []
    for rec in records.values():
        if rec["method"] != "ms":
            continue
        n, pitch, points = rec["n"], rec["pitch_m"], rec["omega_points"]
        ms, ms_mbe = rec["p_v_kw_per_m3"], records[_key("ms-mbe", n, pitch, points)]["p_v_kw_per_m3"]
        sm = p_v("sm-mbe", n, pitch, points)
        rows.append({"n": n, "pitch_m": pitch, "omega_points": points, "ms": ms, "ms-mbe": ms_mbe, "sm-mbe": sm,
                     "ms_seconds": rec["seconds"], "ms-mbe_error": ms_mbe / ms - 1.0, "sm-mbe_error": sm / ms - 1.0})
    return sorted(rows, key=lambda r: (r["omega_points"], r["pitch_m"], r["n"]))


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """|relative error| of p_v against MS versus N, one line per method and pitch (log-log PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    pitches = sorted({r["pitch_m"] for r in rows})
    for i, pitch in enumerate(pitches):
        sel = [r for r in rows if r["pitch_m"] == pitch and r["omega_points"] == len(OMEGA_TRAIN)]
        for method, style in (("ms-mbe", "-o"), ("sm-mbe", "--s")):
            ax.plot([r["n"] for r in sel], [max(abs(r[f"{method}_error"]) * 100, 1e-3) for r in sel], style,
                    color=f"C{i}", label=f"{method}, pitch {pitch:g} m")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("N (grid farm, R 3 m, D 0.5 m)")
    ax.set_ylabel("|p_v error| vs MS (%)")
    ax.set_title("MBE truncation error, N46229")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--report", action="store_true", help="print the table (with sm-mbe) and write the plot")
    parser.add_argument("--plot", type=Path, default=Path("docs/mbe_truncation.png"))
    args = parser.parse_args(argv)
    if not args.report:
        measure(args.out)
        return
    data = json.loads(args.out.read_text())
    rows = table(data)
    data["table"] = rows
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    print("| N | pitch (m) | ω points | MS p_v (kW/m³) | ms-mbe vs MS | sm-mbe vs MS | MS time (s) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']} | {r['pitch_m']:g} | {r['omega_points']} | {r['ms']:.4f} | {100 * r['ms-mbe_error']:+.3f} % "
              f"| {100 * r['sm-mbe_error']:+.3f} % | {r['ms_seconds']:.1f} |")
    plot(rows, args.plot)


if __name__ == "__main__":
    main()
