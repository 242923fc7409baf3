"""A closed dashboard session leaves nothing behind that keeps it alive (the load test's memory rounds)."""

from __future__ import annotations

import gc
import weakref

from fakes import CountingEvaluator

from wecviz.dashboard.session import DashboardSession


def test_a_closed_session_is_garbage_collected():
    s = DashboardSession(evaluator_factory=lambda site, scenario, method: CountingEvaluator(method),
                         auto_exact=False, evaluation="sync")
    s.template()
    s.layout.layout_map.drop(list(s.model.x[:4]) + [110.0], list(s.model.y[:4]) + [-95.0])
    assert s.model.x[4] == 110.0  # the drag was applied
    s.close()
    refs = [weakref.ref(obj) for obj in (s, s.model, s.layout, s.ga, s.optimise, s.compare)]
    del s
    gc.collect()
    assert [r() is None for r in refs] == [True] * len(refs)
