"""A closed dashboard session leaves nothing behind that keeps it alive (the load test's memory rounds)."""

from __future__ import annotations

import asyncio
import gc
import sys
import time
import weakref

import pytest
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


def rss_mib() -> float:
    """Resident memory of this process (MiB, Linux /proc)."""
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("VmRSS")) / 1024


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc malloc_trim and /proc: Linux only")
def test_freed_heap_memory_goes_back_to_the_os():
    """What a closed session freed stays resident until the heap is trimmed (the load test's slow growth)."""
    from wecviz.dashboard import backend

    blocks = [bytearray(4096) for _ in range(25_000)]  # ~100 MiB from the C heap (below the mmap threshold)
    for block in blocks:
        block[::512] = b"x" * 8  # touch every page
    keep = blocks[::64]  # a few live blocks pin the heap: freed pages between them stay mapped
    del blocks
    gc.collect()
    before = rss_mib()
    assert backend.release_freed_memory()
    assert before - rss_mib() > 50.0  # most of the freed ~98 MiB returned
    assert len(keep) == 391


def test_memory_release_is_scheduled_once_for_sessions_closing_together(monkeypatch):
    from wecviz.dashboard import backend

    calls = []
    monkeypatch.setattr(backend, "release_freed_memory", lambda: calls.append(time.monotonic()) or True)
    monkeypatch.setattr(backend, "MEMORY_RELEASE_DELAY_S", 0.05)

    async def close_four_sessions() -> None:
        t0 = time.monotonic()
        for _ in range(4):
            backend.release_freed_memory_soon()
        assert calls == []  # not yet: after the sessions' garbage collection
        await asyncio.sleep(0.3)
        assert len(calls) == 1 and calls[0] - t0 >= 0.05
        backend.release_freed_memory_soon()  # a later close schedules another
        await asyncio.sleep(0.3)
        assert len(calls) == 2

    asyncio.run(close_four_sessions())
    backend.release_freed_memory_soon()  # no event loop: at once
    assert len(calls) == 3



def test_writes_to_a_closed_page_are_not_logged_as_server_errors(caplog):
    """Issue 13, a quiet log: Bokeh still sending to a page the user closed is not an error; others are."""
    from tornado.iostream import StreamClosedError
    from tornado.websocket import WebSocketClosedError

    from wecviz.dashboard import backend

    loop = asyncio.new_event_loop()
    try:
        backend.quiet_closed_page_writes(loop)
        handler = loop.get_exception_handler()
        backend.quiet_closed_page_writes(loop)
        assert loop.get_exception_handler() is handler  # installed once
        with caplog.at_level("ERROR", logger="asyncio"):
            for exc in (WebSocketClosedError(), StreamClosedError()):
                loop.call_exception_handler({"message": "Task exception was never retrieved", "exception": exc})
            assert not caplog.records
            loop.call_exception_handler({"message": "Task exception was never retrieved", "exception": ValueError("real")})
        assert len(caplog.records) == 1 and "real" in caplog.text
    finally:
        loop.close()
