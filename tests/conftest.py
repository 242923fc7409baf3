"""Shared pytest set-up: the ``ui`` marker (Playwright browser tests) and their fixtures.

Browser tests run in the default ``python -m pytest -q`` when a Chromium binary
exists (``/usr/bin/chromium``, or ``$CHROMIUM_PATH``); otherwise they are skipped
with the reason. ``--no-ui`` (or ``WECVIZ_UI=0``) skips them on purpose.
Playwright drives the system Chromium through ``executable_path``; never run
``playwright install``.
"""

from __future__ import annotations

import os

# Small dense solves dominate the test suite: multi-threaded BLAS only adds contention on 2 cores.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("CHROMIUM_PATH", "/usr/bin/chromium")
APP_RE = re.compile(r"Bokeh app running at: http://[^:/]+:(\d+)/(\w+)")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--no-ui", action="store_true", help="skip the Playwright browser tests (marker ui)")


def _ui_skip_reason(config: pytest.Config) -> str | None:
    if config.getoption("--no-ui") or os.environ.get("WECVIZ_UI") == "0":
        return "browser tests disabled (--no-ui or WECVIZ_UI=0)"
    if not os.access(CHROMIUM, os.X_OK):
        return f"no Chromium at {CHROMIUM} (apt-get install chromium, or set CHROMIUM_PATH)"
    try:
        import playwright  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install playwright pytest-playwright)"
    return None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    reason = _ui_skip_reason(config)
    if reason is None:
        return
    for item in items:
        if "ui" in item.keywords:
            item.add_marker(pytest.mark.skip(reason=reason))


@pytest.fixture(scope="session")
def browser_type_launch_args(browser_type_launch_args):
    """pytest-playwright's launch arguments, pointed at the system Chromium, offline-friendly."""
    return {
        **browser_type_launch_args,
        "executable_path": CHROMIUM,
        "args": ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-background-networking",
                 "--disable-component-update", "--host-resolver-rules=MAP localhost 127.0.0.1"],
    }


@pytest.fixture(scope="session")
def browser_context_args(browser_context_args):
    """A 1366x768 viewport (the smallest layout the dashboard targets)."""
    return {**browser_context_args, "viewport": {"width": 1366, "height": 768}}


def ui_app_path() -> Path:
    """The app file the browser tests serve (see :func:`app_server`)."""
    if os.environ.get("WECVIZ_UI_APP"):
        return Path(os.environ["WECVIZ_UI_APP"])
    from wecviz.dashboard import backend

    return REPO / "app.py" if backend.surrogate_available() else REPO / "tests" / "ui" / "double_app.py"


def pytest_report_header(config: pytest.Config) -> str | None:
    reason = _ui_skip_reason(config)
    if reason:
        return f"browser tests: skipped ({reason})"
    return f"browser tests: {CHROMIUM}, serving {ui_app_path().relative_to(REPO)}"


def serve_app(log_path: Path, app: Path, extra: list[str] | None = None, timeout_s: float = 90.0):
    """Start ``panel serve APP --port 0`` on localhost, with the README's flags; returns (process, url, log file handle)."""
    from wecviz.dashboard.loadtest import readme_serve_flags  # imports Panel: only for the browser tests

    log = open(log_path, "w")  # a file, not a pipe: an undrained pipe eventually blocks the server
    proc = subprocess.Popen(
        [sys.executable, "-m", "panel", "serve", str(app), "--port", "0", "--address", "127.0.0.1",
         "--unused-session-lifetime", "2000", "--check-unused-sessions", "1000", *readme_serve_flags(), *(extra or [])],
        cwd=str(REPO), stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.time() + timeout_s
    while not (m := APP_RE.search(log_path.read_text())):
        if proc.poll() is not None or time.time() > deadline:
            proc.kill()
            log.close()
            pytest.fail(f"panel serve did not start:\n{log_path.read_text()[-3000:]}")
        time.sleep(0.1)
    return proc, f"http://localhost:{m.group(1)}/{m.group(2)}", log


def stop_app(proc: subprocess.Popen, log) -> None:
    """Terminate a server started by :func:`serve_app`."""
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)
    log.close()


@pytest.fixture(scope="session")
def app_server(tmp_path_factory):
    """``panel serve app.py --port 0`` for the whole test session: yields (url, log path).

    ``WECVIZ_UI_APP`` names the app file; default: app.py when the sm-mbe models are shipped,
    else tests/ui/double_app.py (the same dashboard on a fast test double, see that file).
    """
    log_path = tmp_path_factory.mktemp("serve") / "panel.log"
    proc, url, log = serve_app(log_path, ui_app_path())
    yield url, log_path
    stop_app(proc, log)


@pytest.fixture(scope="session")
def app_url(app_server) -> str:
    """URL of the served dashboard."""
    return app_server[0]
