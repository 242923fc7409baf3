"""The Panel dashboard: per-session param models (FarmModel, GASession) and their views.

``create_app()`` builds one session's page; ``serve_app()``, which ``app.py`` calls (``panel serve app.py``),
puts it into the served session's document.
Model objects are usable without a browser (see tests/test_dashboard*.py).
"""

from wecviz import optional
from wecviz.dashboard.ga import GASession
from wecviz.dashboard.model import FarmModel

__all__ = ["FarmModel", "GASession", "create_app", "serve_app"]


def create_app(**kwargs):
    """Build the dashboard page for the current session (see :func:`wecviz.dashboard.session.create_app`)."""
    session = optional.load("wecviz.dashboard.session", "the dashboard page (Panel, HoloViews, Bokeh)")
    return session.create_app(**kwargs)


def serve_app(**kwargs):
    """Serve the dashboard in the current server session (see :func:`wecviz.dashboard.session.serve_app`)."""
    session = optional.load("wecviz.dashboard.session", "the dashboard page (Panel, HoloViews, Bokeh)")
    session.serve_app(**kwargs)
