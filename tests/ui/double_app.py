"""The dashboard served with the layout-sensitive test double instead of FarmEvaluator.

Used by the browser tests when the sm-mbe models are not shipped (ms-mbe takes tens of
seconds per design on a loaded 2-core machine, too slow for interactive tests); the UI,
threads and streams are the real ones, only the numbers come from the double.
"""

import sys
from pathlib import Path

import panel as pn

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from fakes import CountingEvaluator

from wecviz.dashboard import serve_app

pn.extension("tabulator", sizing_mode="stretch_width", notifications=False)

_evaluators: dict = {}


def factory(site: str, scenario: str, method: str) -> CountingEvaluator:
    """One double per (site, scenario, method); slow enough that a GA can be stopped mid-run."""
    key = (site, scenario, method)
    if key not in _evaluators:
        _evaluators[key] = CountingEvaluator(method, delay_s=0.5 if method == "ms" else 0.05)
        _evaluators[key].site_factor = 1.0 + 0.1 * (sum(map(ord, site)) % 7)
    return _evaluators[key]


serve_app(evaluator_factory=factory, evaluation="sync")
