"""Styling helpers: the project's CSS (assets/wecviz.css) applied inside Panel's shadow DOM."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import panel as pn

from wecviz.dashboard import backend


@lru_cache(maxsize=1)
def css() -> str:
    """The project stylesheet text (read once per process; read-only)."""
    path = backend.REPO_ROOT / "assets" / "wecviz.css"
    return path.read_text() if path.exists() else ""


def html(obj: str = "", **kwargs: Any) -> pn.pane.HTML:
    """An HTML pane that carries the project stylesheet (panes render in shadow DOM)."""
    kwargs.setdefault("sizing_mode", "stretch_width")
    kwargs.setdefault("margin", (2, 10))
    return pn.pane.HTML(obj, stylesheets=[css()], **kwargs)


def section(text: str, big: bool = False, **kwargs: Any) -> pn.pane.HTML:
    """A section heading."""
    return html(f'<div class="wv-section{" big" if big else ""}">{text}</div>', **kwargs)
