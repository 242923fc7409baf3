"""Does the reduced 20-point frequency grid keep the ranking of the 200-point grid (MS, iterative)?

Re-evaluates the GA optimum and the first K random layouts of a ``wecviz optimize --percentile``
run (its checkpoint .npz) by MS on both grids and writes their p_v and Spearman rank correlation.
Run: ``python docs/optimization/rank_check.py RESULT.json CHECKPOINT.npz K OUT.json``.
"""

import json
import sys

import numpy as np
from scipy.stats import spearmanr

from wecviz.conventions import default_omega
from wecviz.evaluate import FarmEvaluator
from wecviz.files import write_text_atomic
from wecviz.optimize.results import read_result
from wecviz.sites import load_site


def main(result: str, checkpoint: str, k: int, out: str) -> None:
    design = read_result(result).design
    data = np.load(checkpoint)
    x = np.vstack([np.array(design.x)[None, :], data["x"][:k]])
    y = np.vstack([np.array(design.y)[None, :], data["y"][:k]])
    m = len(x)
    site = load_site(result.split("optimize-")[1].split("-")[1])
    p_v = {}
    for n_omega in (20, 200):
        evaluator = FarmEvaluator(site, method="ms", omega=default_omega(n_omega))
        metrics = evaluator.evaluate_population(
            radius=np.full(m, design.radius), draft=np.full(m, design.draft), x=x, y=y,
            pto_damping=np.tile(design.pto_damping, (m, 1)), pto_stiffness=np.tile(design.pto_stiffness, (m, 1)))
        p_v[n_omega] = np.asarray(metrics.p_v_kw_per_m3, dtype=float).tolist()
        print(n_omega, p_v[n_omega], flush=True)
    rho = float(spearmanr(p_v[20], p_v[200]).statistic)
    record = {"result": result, "n_layouts": k, "p_v_20_omega": p_v[20], "p_v_200_omega": p_v[200],
              "spearman_rho": rho, "optimum_first": True,
              "optimum_rank_20": int(np.argsort(np.argsort(-np.array(p_v[20])))[0]),
              "optimum_rank_200": int(np.argsort(np.argsort(-np.array(p_v[200])))[0])}
    write_text_atomic(out, json.dumps(record, indent=1))
    print(json.dumps(record))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4])
