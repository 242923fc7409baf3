"""Deferred pane updates for ``pn.Tabs(dynamic=True)``.

With dynamic tabs, a pane in a hidden tab keeps the Bokeh models of its last render,
now detached from the document; replacing its ``object`` then builds models without a
document, which Panel styles with CDN stylesheet URLs (broken offline). So plot panes of
hidden tabs are updated when their tab is shown again.
"""

from __future__ import annotations

from typing import Any

import panel as pn


class TabDeferrer:
    """Set a pane's object now if its tab is visible (or no tabs are attached), else on show."""

    def __init__(self) -> None:
        self.tabs: pn.Tabs | None = None
        self._pending: dict[int, tuple[Any, int, Any]] = {}

    def attach(self, tabs: pn.Tabs) -> None:
        """Follow ``tabs``; pending updates of a tab are applied when it becomes active."""
        self.tabs = tabs
        tabs.param.watch(self._on_active, "active")

    def set(self, pane: Any, obj: Any, tab: int) -> None:
        """``pane.object = obj`` now, or when tab ``tab`` is next shown."""
        if self.tabs is None or self.tabs.active == tab:
            self._pending.pop(id(pane), None)
            pane.object = obj
        else:
            self._pending[id(pane)] = (pane, tab, obj)

    def _on_active(self, event: Any) -> None:
        due = [k for k, (_, tab, _) in self._pending.items() if tab == event.new]
        with pn.io.hold():
            for k in due:
                pane, _, obj = self._pending.pop(k)
                pane.object = obj
