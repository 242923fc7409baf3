"""Deferred pane updates for ``pn.Tabs(dynamic=True)``.

With dynamic tabs, a pane in a hidden tab keeps the Bokeh models of its last render,
now detached from the document; replacing its ``object`` then builds models without a
document, which Panel styles with CDN stylesheet URLs (broken offline). So plot panes of
hidden tabs are updated when their tab is shown again. Work that only a hidden tab needs
(its plots, built from site data) is deferred the same way (:meth:`TabDeferrer.call`), so a
session does not build what the user has not opened.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Any

import panel as pn


class TabDeferrer:
    """Set a pane's object now if its tab is visible (or no tabs are attached), else on show.

    ``opens_on``: the tab the page will open on, for updates made before :meth:`attach` (the
    session's views are built before its Tabs); ``None`` treats every tab as visible until then.
    """

    def __init__(self, opens_on: int | None = None) -> None:
        self.tabs: pn.Tabs | None = None
        self.opens_on = opens_on
        self._pending: dict[Hashable, tuple[int, Callable[[], None]]] = {}

    def attach(self, tabs: pn.Tabs) -> None:
        """Follow ``tabs``; pending updates of a tab are applied when it becomes active."""
        self.tabs = tabs
        tabs.param.watch(self._on_active, "active")

    def visible(self, tab: int) -> bool:
        """Whether tab ``tab`` is shown (every tab is, when there are no tabs and no ``opens_on``)."""
        if self.tabs is not None:
            return self.tabs.active == tab
        return self.opens_on is None or self.opens_on == tab

    def set(self, pane: Any, obj: Any, tab: int) -> None:
        """``pane.object = obj`` now, or when tab ``tab`` is next shown."""
        self.call(id(pane), lambda: setattr(pane, "object", obj), tab)

    def call(self, key: Hashable, fn: Callable[[], None], tab: int) -> None:
        """Run ``fn()`` now if tab ``tab`` is shown, else once when it is next shown.

        A later call with the same ``key`` replaces a pending one (only the newest update runs).
        """
        if self.visible(tab):
            self._pending.pop(key, None)
            fn()
        else:
            self._pending[key] = (tab, fn)

    def _on_active(self, event: Any) -> None:
        due = [k for k, (tab, _) in self._pending.items() if tab == event.new]
        with pn.io.hold():
            for k in due:
                _, fn = self._pending.pop(k)
                fn()
