"""``wecviz bench surrogate``: sm-mbe population speed vs ms per design, measured side by side.

Keys (in the section result and as row names): ``sm_mbe_population_200_s`` (p_v of 200 random
5-WEC designs at once by sm-mbe, 200 frequencies, full site climate, models loaded, no caches
shared between designs: every design has its own plant and layout), ``ms_design_s`` (one such
design by ms), their per-design speed-up, and the split of the sm-mbe time (surrogate terms,
MBE assembly + dynamics without and with the committee spread of p_v), and the fast population
path (:func:`fast_path_study`: each lever alone and combined, its p_v change against the
200-point grid and the full committee, and its time measured side by side with the baseline).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from wecviz.bench.ga_calls import compare_markdown, compare_trees
from wecviz.bench.timing import best_of_wall_cpu, median_time
from wecviz.conventions import default_omega
from wecviz.dynamics import body_mass, hydrostatic_stiffness, solve_motion
from wecviz.evaluate import ADAPTIVE_NODES, FarmEvaluator, adaptive_omega
from wecviz.hydro._threads import single_threaded_torch
from wecviz.hydro.mbe import pair_geometry
from wecviz.hydro.providers import MBEProvider
from wecviz.hydro.surrogate import family_inputs, load_default_terms, load_student_terms
from wecviz.learn.validation import design_arrays, random_designs
from wecviz.sites import load_site

SITE = "N46229"


@dataclass(frozen=True)
class Lever:
    """One configuration of the population path: frequency grid and the networks of the mean.

    ``nodes``: None = the default 200-point uniform grid; ``grid`` "uniform" or "adaptive"
    (:func:`wecviz.evaluate.adaptive_omega`); ``mean_members``: None = the whole committee;
    ``distilled``: the distilled students (:func:`wecviz.hydro.surrogate.load_student`) instead
    of the committee.
    """

    name: str
    grid: str = "uniform"
    nodes: int | None = None
    mean_members: int | None = None
    distilled: bool = False

    def omega(self, site: Any) -> Any:
        if self.nodes is None:
            return default_omega()
        return adaptive_omega(site, self.nodes) if self.grid == "adaptive" else default_omega(self.nodes)


LEVERS: tuple[Lever, ...] = (
    Lever("baseline (200 uniform, 5 members)"),
    Lever("uniform 100", nodes=100),
    Lever("adaptive 60", "adaptive", 60),
    Lever(f"adaptive {ADAPTIVE_NODES} (omega='adaptive', committee)", "adaptive", ADAPTIVE_NODES),
    Lever("mean of 3 members", mean_members=3),
    Lever("mean of 1 member", mean_members=1),
    Lever(f"adaptive {ADAPTIVE_NODES} + mean of 3 members", "adaptive", ADAPTIVE_NODES, 3),
    Lever("adaptive 60 + mean of 1 member", "adaptive", 60, 1),
    *(Lever(f"distilled + adaptive {k}", "adaptive", k, distilled=True) for k in (60, 70, ADAPTIVE_NODES)),
)
"""The levers of issue 14 (Deliver 6), alone and combined; the first is the reference."""

GA_CALLS = 30
"""Timed GA calls (new populations) per code version in :func:`wecviz.bench.ga_calls.compare_trees`."""

ACCURACY_SEEDS: tuple[int, ...] = (11, 12, 13)
"""Design sets of :func:`accuracy_over_seeds`: seed 11 is the timed set, 12 and 13 are hold-outs."""


def _lever_terms(lever: Lever, terms: Any, student: Any) -> Any:
    """The terms a lever evaluates: the students or the committee (mean of its first members)."""
    if lever.distilled:
        if student is None:
            raise ValueError(f"lever {lever.name!r}: no distilled students are shipped (run `wecviz distill`)")
        return student
    return terms.with_mean_members(lever.mean_members)


def accuracy_over_seeds(levers: tuple[Lever, ...] = LEVERS, seeds: tuple[int, ...] = ACCURACY_SEEDS,
                        n_designs: int = 200, site_id: str = SITE, terms: Any = None, student: Any = None
                        ) -> list[dict[str, Any]]:
    """p_v change of each lever against ``levers[0]`` on ``n_designs`` random designs per seed (no timing).

    Returns one dict per lever: name, designs (all seeds), p99_percent and worst_percent over all of
    them, and by_seed {seed: (p99, worst)} in percent.
    """
    site = load_site(site_id)
    terms = terms or load_default_terms()
    if student is None and any(lv.distilled for lv in levers):
        student = load_student_terms()
    changes: dict[str, list] = {lv.name: [] for lv in levers}
    with single_threaded_torch():
        for seed in seeds:
            arrays = design_arrays(random_designs(n_designs, seed=seed))
            reference = None
            for lever in levers:
                provider = MBEProvider(_lever_terms(lever, terms, student), "sm-mbe", spread=False)
                pv = FarmEvaluator(site, omega=lever.omega(site), provider=provider).evaluate_population(*arrays).p_v_kw_per_m3
                reference = pv if reference is None else reference
                changes[lever.name].append(100 * np.abs(pv / reference - 1))
    out = []
    for lever in levers:
        pooled = np.concatenate(changes[lever.name])
        out.append({"name": lever.name, "designs": int(pooled.size), "p99_percent": float(np.percentile(pooled, 99)),
                    "worst_percent": float(pooled.max()),
                    "by_seed": {seed: (float(np.percentile(c, 99)), float(c.max()))
                                for seed, c in zip(seeds, changes[lever.name])}})
    return out


def fast_path_study(n_designs: int = 200, seed: int = 11, site_id: str = SITE, levers: tuple[Lever, ...] = LEVERS,
                    repeat: int = 7, terms: Any = None, student: Any = None) -> list[dict[str, Any]]:
    """p_v change and time of each lever on ``n_designs`` random 5-WEC designs (sm-mbe, GA hot path).

    The reference is ``levers[0]``. Changes are |p_v / p_v_ref - 1| in percent (p99 and worst over
    the designs); times are the best of ``repeat`` calls (wall and process CPU, one torch thread,
    models loaded and grids built before timing, the one-body terms recomputed in every call). Returns one dict per lever: name, nodes,
    mean_members, p99_percent, worst_percent, wall_s, cpu_s.
    """
    site = load_site(site_id)
    arrays = design_arrays(random_designs(n_designs, seed=seed))
    terms = terms or load_default_terms()
    if student is None and any(lv.distilled for lv in levers):
        student = load_student_terms()
    out = []
    reference = None
    with single_threaded_torch():
        for lever in levers:
            provider = MBEProvider(_lever_terms(lever, terms, student), "sm-mbe", spread=False)
            ev = FarmEvaluator(site, omega=lever.omega(site), provider=provider)
            pv = ev.evaluate_population(*arrays).p_v_kw_per_m3  # also the warm-up
            reference = pv if reference is None else reference
            change = 100 * np.abs(pv / reference - 1)
            lever_terms = provider.terms

            def call(ev: FarmEvaluator = ev, lever_terms: Any = lever_terms) -> None:
                lever_terms.clear_single_cache()  # a GA's next population has new plants: no reuse between repeats
                ev.evaluate_population(*arrays)

            wall, cpu = best_of_wall_cpu(call, repeat)
            out.append({"name": lever.name, "nodes": ev.omega.size,
                        "mean_members": "1 (distilled)" if lever.distilled else lever.mean_members or terms.models.members,
                        "p99_percent": float(np.percentile(change, 99)), "worst_percent": float(change.max()),
                        "wall_s": wall, "cpu_s": cpu})
    return out


STAGES: tuple[tuple[str, str], ...] = (
    ("single", "one-body terms (committee, spline)"),
    ("pair", "pair terms (networks, spline, phase/decay transforms, ordering)"),
    ("assembly", "MBE assembly and the incident wave at the bodies"),
    ("solve", "impedance and the 5x5 complex solves"),
    ("metrics", "power, isolated bodies, climate weighting, worst heave"),
    ("total", "total (evaluate_population)"),
)
"""Keys and table labels of :func:`stage_split`, in the order of the data flow."""


def stage_split(lever: Lever, site: Any, arrays: tuple, terms: Any, repeat: int = 7, student: Any = None
                ) -> dict[str, float]:
    """Best-of-``repeat`` process CPU time (s) of each stage of one lever's population path.

    Keys (:data:`STAGES`): ``single`` (one-body terms, from scratch), ``pair`` (pair terms, the
    one-body terms cached), ``assembly`` (provider call with the incident wave minus both),
    ``solve`` (:func:`wecviz.dynamics.solve_motion` of the coefficients), ``metrics`` (the metrics
    minus the solve), ``total``; plus ``terms`` = single + pair and ``dynamics`` = solve + metrics.
    Call inside :func:`single_threaded_torch`.
    """
    R, D, x, y, bpto, kpto = arrays
    lever_terms = _lever_terms(lever, terms, student)
    provider = MBEProvider(lever_terms, "sm-mbe", spread=False)
    ev = FarmEvaluator(site, omega=lever.omega(site), provider=provider)
    omega = ev.omega
    _, _, L, psi = pair_geometry(x, y, 0.0)
    coeffs = ev.hydrodynamics(R, D, x, y)
    mass, hydrostatic = body_mass(R, D, ev.env), hydrostatic_stiffness(R, ev.env)

    def cold(func: Any) -> Any:
        def run() -> None:
            lever_terms.clear_single_cache()  # no reuse between repeats: every call computes its plants
            func()
        return run

    calls = {
        "single": cold(lambda: lever_terms.single(R, D, omega)),
        "pair": lambda: lever_terms.pair(R, D, L, psi, omega),  # after a single(): its plants are cached
        "coefficients": cold(lambda: ev.hydrodynamics(R, D, x, y)),
        "solve": lambda: solve_motion(omega, mass, hydrostatic, coeffs.added_mass, coeffs.radiation_damping,
                                      coeffs.excitation_force, bpto, kpto),
        "evaluation": lambda: ev.metrics_from_coefficients(coeffs, R, D, bpto, kpto),
        "total": cold(lambda: ev.evaluate_population(*arrays)),
    }
    times = {}
    for name, func in calls.items():
        lever_terms.single(R, D, omega)
        func()
        times[name] = best_of_wall_cpu(func, repeat)[1]
    out = {"single": times["single"], "pair": times["pair"],
           "assembly": times["coefficients"] - times["single"] - times["pair"], "solve": times["solve"],
           "metrics": times["evaluation"] - times["solve"], "total": times["total"]}
    return out | {"terms": out["single"] + out["pair"], "dynamics": out["solve"] + out["metrics"]}


def study_markdown(study: list[dict[str, Any]], n_designs: int, seed: int) -> str:
    """Markdown table of :func:`fast_path_study` (its rows in the order given)."""
    base = study[0]
    lines = ["| lever | nodes | members in the mean | p_v change p99 | worst | CPU (ms) | wall (ms) | CPU vs baseline |",
             "|---|---|---|---|---|---|---|---|"]
    for r in study:
        lines.append(f"| {r['name']} | {r['nodes']} | {r['mean_members']} | {r['p99_percent']:.3f} % | "
                     f"{r['worst_percent']:.3f} % | {1e3 * r['cpu_s']:.1f} | {1e3 * r['wall_s']:.1f} | "
                     f"{r['cpu_s'] / base['cpu_s']:.2f}x |")
    return (f"{n_designs} random designs (seed {seed}), site {SITE}, sm-mbe committee mean, best of the repeats; "
            "changes against the first row.\n\n" + "\n".join(lines))


def _verdict(ga_calls: dict[str, Any], ga_name: str, accuracy: dict[str, Any], networks_cpu: float,
             student_cpu: float | None) -> str:
    """The closing paragraph of the section: what the GA pays against the 20 ms goal and the 0.1 % budget."""
    ms, p99 = 1e3 * ga_calls["cpu_s_median"], accuracy["p99_percent"]
    within = p99 <= 0.1
    text = (f"The GA's fast path (`studies.make_evaluator`: {ga_name}) costs the GA {ms:.1f} ms CPU (median; best "
            f"{1e3 * ga_calls['cpu_s_best']:.1f} ms) per population of {ga_calls['designs']} designs at a p_v change "
            f"of p99 {p99:.3f} % over {accuracy['designs']} designs ({'within' if within else 'outside'} the 0.1 % "
            "budget). ")
    if ms <= 20 and within:
        return text + "The 20 ms goal is met."
    nets = "" if student_cpu is None else (f" The students' forward passes take {1e3 * student_cpu:.1f} ms against "
                                           f"the committee's {1e3 * networks_cpu:.1f} ms;")
    return (text + "The 20 ms goal is not met." + nets + " the rest is per-frequency work on the nodes (the stage "
            "table: the pair terms' elementwise transforms, the assembly, the solves and the metrics), and fewer "
            "nodes leave the budget (the distilled rows above).")


def bench_surrogate(quick: bool = False, repeat: int = 7, ms_repeat: int = 1) -> dict:
    """200 random designs by sm-mbe (median of ``repeat``) vs one by ms (quick: 8 designs, 8 omega, once)."""
    import torch  # heavy optional dependency of the surrogate path

    n_designs, n_omega = (8, 8) if quick else (200, 200)
    repeat = 1 if quick else repeat
    # first, what the GA pays: new populations, each code version in its own fresh process
    ga_calls = compare_trees(calls=3 if quick else GA_CALLS, n_designs=n_designs)
    ga_now = ga_calls[-1]
    omega = default_omega(n_omega)
    site = load_site(SITE)
    designs = random_designs(n_designs, seed=11)
    R, D, x, y, B, K = design_arrays(designs)
    terms = load_default_terms()
    ev = FarmEvaluator(site, provider=MBEProvider(terms, "sm-mbe"), omega=omega)
    ev_mean = FarmEvaluator(site, provider=MBEProvider(terms, "sm-mbe", spread=False), omega=omega)
    _, _, L, psi = pair_geometry(x, y, 0.0)

    def terms_only():
        terms.clear_single_cache()  # no reuse between repeats: every call computes its plants
        terms.single(R, D, omega)
        terms.pair(R, D, L, psi, omega)

    # the committee forward passes alone (the floor of the sm-mbe path): the rows the population needs,
    # radiation once per unordered pair, excitation once per ordered pair
    committees = terms.models.committees
    n = x.shape[1]
    upper = [j for j, (p, q) in enumerate((p, q) for p in range(n) for q in range(n) if p != q) if p < q]
    Rb, Db = np.repeat(R, L.shape[1]), np.repeat(D, L.shape[1])
    Ru, Du = np.repeat(R, len(upper)), np.repeat(D, len(upper))
    rows = {"single_a": family_inputs("single_a", R, D), "single_b": family_inputs("single_b", R, D),
            "single_f": family_inputs("single_f", R, D),
            "pair_self": family_inputs("pair_self", Ru, Du, L[:, upper].reshape(-1)),
            "pair_cross": family_inputs("pair_cross", Ru, Du, L[:, upper].reshape(-1)),
            "pair_exc": family_inputs("pair_exc", Rb, Db, L.reshape(-1), psi.reshape(-1))}
    rows = {f: torch.as_tensor(v, dtype=torch.float32) for f, v in rows.items()}

    def networks_only(nets: dict = committees) -> None:
        with torch.no_grad():
            for family, inputs in rows.items():
                nets[family](inputs)

    # one torch thread: on this shared 2-core machine two threads were 5-20x slower under load
    with single_threaded_torch():
        for f in (terms_only, networks_only, lambda: ev_mean.evaluate_population(R, D, x, y, B, K)):
            f()  # warm-up (interpolation matrix, torch kernels)
        threads = torch.get_num_threads()
        t_terms = median_time(terms_only, repeat)
        t_networks = median_time(networks_only, repeat)
        t_mean = median_time(lambda: ev_mean.evaluate_population(R, D, x, y, B, K), repeat)
        t_full = median_time(lambda: ev.evaluate_population(R, D, x, y, B, K), repeat)
    ev_ms = FarmEvaluator(site, method="ms", omega=omega)
    one = [a[:1] for a in (R, D, x, y, B, K)]
    t_ms = median_time(lambda: (ev_ms.provider.clear() if hasattr(ev_ms.provider, "clear") else None,
                                 ev_ms.evaluate_population(*one)), ms_repeat)
    speedup = t_ms / (t_mean / n_designs)
    student = load_student_terms()
    levers = tuple(lv for lv in LEVERS if student is not None or not lv.distilled)
    study = fast_path_study(n_designs, repeat=1 if quick else repeat, terms=terms, levers=levers, student=student)
    fast_lever = next(lv for lv in LEVERS if lv.grid == "adaptive" and lv.nodes == ADAPTIVE_NODES
                      and lv.mean_members is None and not lv.distilled)
    fast = next(r for r in study if r["name"] == fast_lever.name)
    ga_lever = next((lv for lv in levers if lv.distilled and lv.nodes == ADAPTIVE_NODES), fast_lever)
    ga = next(r for r in study if r["name"] == ga_lever.name)
    checked = (LEVERS[0], fast_lever, *(lv for lv in levers if lv.distilled))
    accuracy = accuracy_over_seeds(checked, ACCURACY_SEEDS[:1] if quick else ACCURACY_SEEDS, n_designs, terms=terms,
                                   student=student)
    ga_accuracy = next(r for r in accuracy if r["name"] == ga_lever.name)
    with single_threaded_torch():
        networks_cpu = best_of_wall_cpu(networks_only, repeat)[1]
        student_cpu = None if student is None else best_of_wall_cpu(
            lambda: networks_only(student.models.committees), repeat)[1]
        split = {lv.name: stage_split(lv, site, (R, D, x, y, B, K), terms, repeat, student)
                 for lv in dict.fromkeys((LEVERS[0], fast_lever, ga_lever))}
    split_lines = ["| stage (CPU ms, best of the repeats) | " + " | ".join(split) + " |",
                   "|---|" + "---|" * len(split)]
    for stage, label in STAGES:
        split_lines.append(f"| {label} | " + " | ".join(f"{1e3 * v[stage]:.1f}" for v in split.values()) + " |")
    pad = " |" * (len(split) - 1)
    split_lines.append(f"| of the terms: committee forward passes (5 members, training grid) | {1e3 * networks_cpu:.1f} |{pad}")
    if student_cpu is not None:
        split_lines.append(f"| of the terms: student forward passes (pair families; one-body: the committee) | "
                           f"{1e3 * student_cpu:.1f} |{pad}")
    table = [
        {"name": "sm_mbe_population_200_s", "value": t_mean, "unit": "s",
         "note": f"p_v of {n_designs} designs, {n_omega} omega, site {SITE}, committee mean (median of {repeat})"},
        {"name": "sm_mbe_population_200_with_spread_s", "value": t_full, "unit": "s",
         "note": "same, plus p_v of each of the K committee members for p_v_std"},
        {"name": "sm_mbe_terms_200_s", "value": t_terms, "unit": "s",
         "note": f"surrogate one- and two-body terms only (torch, {threads} threads)"},
        {"name": "sm_mbe_networks_200_s", "value": t_networks, "unit": "s",
         "note": f"the committee forward passes alone ({sum(len(v) for v in rows.values())} input rows x "
                 f"{terms.models.members} members; the floor of the path)"},
        {"name": "ms_design_s", "value": t_ms, "unit": "s",
         "note": f"one design by ms, {n_omega} omega, cold caches (median of {ms_repeat})"},
        {"name": "speedup_per_design", "value": speedup, "unit": "x", "note": f"ms_design_s / (sm_mbe_population_200_s / {n_designs})"},
        {"name": "sm_mbe_population_200_best_s", "value": study[0]["wall_s"], "unit": "s",
         "note": f"baseline again, best of {repeat}; CPU {study[0]['cpu_s']:.4f} s (fast_path_study)"},
        {"name": "sm_mbe_population_200_fast_s", "value": fast["wall_s"], "unit": "s",
         "note": f"omega='adaptive' ({fast['nodes']} nodes), full committee mean, best of {repeat}, same run; "
                 f"CPU {fast['cpu_s']:.4f} s; p_v change p99 {fast['p99_percent']:.3f} %, worst "
                 f"{fast['worst_percent']:.3f} %"},
        {"name": "sm_mbe_population_200_fast_cpu_ratio", "value": fast["cpu_s"] / study[0]["cpu_s"], "unit": "x",
         "note": "CPU time of the fast path / the baseline's, same run"},
        {"name": "sm_mbe_population_200_ga_cpu_s", "value": ga["cpu_s"], "unit": "s",
         "note": f"the GA's fast path (studies.make_evaluator: {ga_lever.name}), CPU, best of {repeat} on one "
                 "population in this process after the other levers (what the GA pays: the ga_calls rows); "
                 f"p_v change p99 {ga_accuracy['p99_percent']:.3f} %, worst {ga_accuracy['worst_percent']:.3f} % over "
                 f"{ga_accuracy['designs']} designs (seeds {', '.join(map(str, ga_accuracy['by_seed']))})"},
    ]
    table += [
        {"name": "sm_mbe_population_200_ga_calls_cpu_s", "value": ga_now["cpu_s_median"], "unit": "s",
         "note": f"what the GA pays: median CPU of {ga_now['calls']} calls of studies.make_evaluator, each on a new "
                 f"population of {n_designs} designs, fresh process; best {ga_now['cpu_s_best']:.4f} s"},
        {"name": "sm_mbe_population_200_ga_calls_wall_s", "value": ga_now["wall_s_median"], "unit": "s",
         "note": f"same calls, median wall; best {ga_now['wall_s_best']:.4f} s"},
        {"name": "sm_mbe_population_200_ga_calls_minflt", "value": ga_now["minflt_median"], "unit": "faults",
         "note": "same calls, median minor page faults per call (resource.getrusage ru_minflt)"},
    ]
    for r in ga_calls[:-1]:
        table.append({"name": f"sm_mbe_population_200_ga_calls_cpu_s_{r['ref']}", "value": r["cpu_s_median"],
                      "unit": "s", "note": f"the same calls with the code of {r['ref']} ({r['label']}), its own "
                                          f"fresh process; best {r['cpu_s_best']:.4f} s, {r['minflt_median']:.0f} "
                                          "minor faults per call"})
    accuracy_lines = ["| lever | " + " | ".join(f"seed {seed} p99 / worst" for seed in accuracy[0]["by_seed"])
                      + " | all designs p99 / worst |", "|---|" + "---|" * (len(accuracy[0]["by_seed"]) + 1)]
    for r in accuracy:
        accuracy_lines.append(f"| {r['name']} | " + " | ".join(f"{p99:.3f} % / {worst:.3f} %" for p99, worst
                                                              in r["by_seed"].values())
                              + f" | {r['p99_percent']:.3f} % / {r['worst_percent']:.3f} % ({r['designs']}) |")
    text = ("200 random feasible designs (`learn.validation.random_designs`, seed 11): every design has its own "
            "R, D, layout and per-device control, so nothing is shared between designs; models loaded and the "
            "cubic-spline matrix to the 200-point grid built before timing. The committee-mean time is what the GA "
            "pays; `with_spread` adds p_v of each of the 5 members (`p_v_std_kw_per_m3`), which the `sm-mbe` "
            "provider computes by default because the terms expose `members()`. One torch thread (two were "
            "5-20x slower on this shared machine). The committee path (200 points, 5 members) cannot reach the 20 ms "
            "target for 200 designs: the committee forward passes alone (`sm_mbe_networks_200_s`: 5 members x 3 layers of 64 SiLU units over "
            "~8,600 input rows, ~1 GFLOP in float32) already take longer on one core of this machine; the "
            "rest is the spline to 200 frequencies, the phase/decay transforms, the MBE assembly and "
            "40,000 5x5 complex solves (see docs/surrogates.md, Speed).\n\n"
            f"**What the GA pays** (`wecviz.bench.ga_calls`): {ga_now['calls']} successive calls of the GA's evaluator "
            f"(`studies.make_evaluator`: distilled + adaptive 80), each on a new random population of {n_designs} "
            "designs (`random_designs`, seeds 1000 + i, drawn before timing, after 3 warm-up calls), each code "
            "version in its own fresh process (one thread), one after the other in this run:\n\n"
            + compare_markdown(ga_calls) + "\n\n"
            "The tables below are measured in this one process after the other configurations (best of the "
            "repeats on the same population, the one-body terms recomputed): their rows compare with each other, "
            "not with the table above.\n\n"
            "**Fast population path** (`wecviz.bench.surrogate.fast_path_study`, each lever alone and "
            "combined, measured side by side in this run; accuracy budget p99 <= 0.1 % of p_v, "
            "docs/validation.md, with hold-out design sets): " + study_markdown(study, n_designs, 11)
            + f"\n\nAccuracy over {accuracy[0]['designs']} designs (`accuracy_over_seeds`, {n_designs} per seed, "
            "each seed against its own 200-point committee reference):\n\n" + "\n".join(accuracy_lines)
            + "\n\nWhere the CPU time goes (`stage_split`: each stage timed on its own, best of the repeats, so the "
            "stages need not add up to the total exactly):\n\n"
            + "\n".join(split_lines)
            + "\n\n" + _verdict(ga_now, ga_lever.name, ga_accuracy, networks_cpu, student_cpu))
    return {"rows": table, "text": text, "study": study, "sm_mbe_population_200_s": t_mean, "ms_design_s": t_ms,
            "sm_mbe_population_200_with_spread_s": t_full, "speedup_per_design": speedup}
