"""``wecviz bench surrogate``: sm-mbe population speed vs ms per design, measured side by side.

Keys (in the section result and as row names): ``sm_mbe_population_200_s`` (p_v of 200 random
5-WEC designs at once by sm-mbe, 200 frequencies, full site climate, models loaded, no caches
shared between designs: every design has its own plant and layout), ``ms_design_s`` (one such
design by ms), their per-design speed-up, and the split of the sm-mbe time (surrogate terms,
MBE assembly + dynamics without and with the committee spread of p_v).
"""

from __future__ import annotations

import statistics
import time

from wecviz.bench import register

SITE = "N46229"


def _median_time(func, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


class _MeanOnly:
    """The committee-mean terms without ``members()`` (p_v without its spread)."""

    def __init__(self, terms):
        self._t = terms
        self.name = "sm-mbe"

    def single(self, *a):
        return self._t.single(*a)

    def pair(self, *a):
        return self._t.pair(*a)


@register("surrogate", "Surrogates (SM-MBE) vs MS")
def bench_surrogate(repeat: int = 7, ms_repeat: int = 1) -> dict:
    import torch

    from wecviz.conventions import default_omega
    from wecviz.evaluate import FarmEvaluator
    from wecviz.hydro.mbe import pair_geometry
    from wecviz.hydro.providers import MBEProvider
    from wecviz.hydro.surrogate import load_default_terms
    from wecviz.learn.validation import _arrays, random_designs
    from wecviz.sites import load_site

    omega = default_omega()
    site = load_site(SITE)
    designs = random_designs(200, seed=11)
    R, D, x, y, B, K = _arrays(designs)
    terms = load_default_terms()
    ev = FarmEvaluator(site, provider=MBEProvider(terms, "sm-mbe"), omega=omega)
    ev_mean = FarmEvaluator(site, provider=MBEProvider(_MeanOnly(terms), "sm-mbe"), omega=omega)
    _, _, L, psi = pair_geometry(x, y, 0.0)

    def terms_only():
        terms.single(R, D, omega)
        terms.pair(R, D, L, psi, omega)

    # one torch thread: on this shared 2-core machine two threads were 5-20x slower under load
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    for f in (terms_only, lambda: ev_mean.evaluate_population(R, D, x, y, B, K)):
        f()  # warm-up (interpolation matrix, torch kernels)
    threads = torch.get_num_threads()
    t_terms = _median_time(terms_only, repeat)
    t_mean = _median_time(lambda: ev_mean.evaluate_population(R, D, x, y, B, K), repeat)
    t_full = _median_time(lambda: ev.evaluate_population(R, D, x, y, B, K), repeat)
    torch.set_num_threads(previous_threads)
    ev_ms = FarmEvaluator(site, method="ms", omega=omega)
    one = [a[:1] for a in (R, D, x, y, B, K)]
    ev_ms.provider.clear() if hasattr(ev_ms.provider, "clear") else None
    t_ms = _median_time(lambda: (ev_ms.provider.clear() if hasattr(ev_ms.provider, "clear") else None,
                                 ev_ms.evaluate_population(*one)), ms_repeat)
    speedup = t_ms / (t_mean / 200.0)
    rows = [
        {"name": "sm_mbe_population_200_s", "value": t_mean, "unit": "s",
         "note": f"p_v of 200 designs, 200 omega, site {SITE}, committee mean (median of {repeat})"},
        {"name": "sm_mbe_population_200_with_spread_s", "value": t_full, "unit": "s",
         "note": "same, plus p_v of each of the K committee members for p_v_std"},
        {"name": "sm_mbe_terms_200_s", "value": t_terms, "unit": "s",
         "note": f"surrogate one- and two-body terms only (torch, {threads} threads)"},
        {"name": "ms_design_s", "value": t_ms, "unit": "s",
         "note": f"one design by ms, 200 omega, cold caches (median of {ms_repeat})"},
        {"name": "speedup_per_design", "value": speedup, "unit": "x", "note": "ms_design_s / (sm_mbe_population_200_s / 200)"},
    ]
    text = ("200 random feasible designs (`learn.validation.random_designs`, seed 11): every design has its own "
            "R, D, layout and per-device control, so nothing is shared between designs; models loaded and the "
            "cubic-spline matrix to the 200-point grid built before timing. The committee-mean time is what the GA "
            "pays; `with_spread` adds p_v of each of the 5 members (`p_v_std_kw_per_m3`), which the `sm-mbe` "
            "provider computes by default because the terms expose `members()`. One torch thread (two were "
            "5-20x slower on this shared machine). The 20 ms target for 200 designs is not met here: the "
            "dynamics and metrics of 200 designs alone take about 0.2 s on this machine (evaluator section), "
            "and every timing is inflated by the load of the other jobs.")
    return {"rows": rows, "text": text, "sm_mbe_population_200_s": t_mean, "ms_design_s": t_ms,
            "sm_mbe_population_200_with_spread_s": t_full, "speedup_per_design": speedup}
