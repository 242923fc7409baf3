"""What the served page loads, and when the server builds its session.

**MathJax only for a page that shows TeX.**

Panel 1.9 and 1.10 add ``bokeh-mathjax`` (1.8 MB of JavaScript, parsed by every new browser
context) to a page whenever its document holds a Panel ``HTML`` model, the model of every
Markdown, HTML and Str pane, whether or not its text has TeX in it
(``panel.io.resources._panel_use_mathjax``, consulted by ``bundle_resources`` when the page is
rendered). Panel has no public switch for this, so :func:`load_mathjax_only_for_tex` replaces
that private predicate with :func:`needs_mathjax`, which asks what the client asks before it
typesets a text: math not disabled and a pair of MathJax's delimiters in the text. Without the
bundle, BokehJS's MathJax provider reports "failed" and a text is shown as it is; Bokeh's own
test for its models (TeX in axis labels, titles, Div) and ``pn.extension("mathjax")`` still add
the bundle.

**No ES-module shim.** Panel adds ``es-module-shims`` (a polyfill that its ESM components,
``ReactiveESM``, load their code through) to every page, as a class-level resource of that model.
No view of the dashboard is an ESM component, so :func:`leave_out_the_esm_shim` takes it off the
process's pages (about 0.1 s of each new browser's main thread).

**The page's files before the session.** With ``panel serve --reuse-sessions warm`` Panel answers a
page request with a kept page's HTML at once and queues the build of the visitor's own session on
the event loop (0.5-0.6 s of CPU on this 2-core machine), where it holds up the page's 20 script and
style requests that follow within 0.1 s. :class:`StaticFilesFirst` holds that build back for
:data:`STATIC_HEADSTART_S`, so the browser parses the scripts while the server builds the session.
"""

from __future__ import annotations

import asyncio
import html
from collections.abc import Iterable
from typing import Any

from bokeh.application.handlers.handler import Handler
from bokeh.document import Document
from bokeh.embed.util import contains_tex_string

PANEL_PREDICATE = "_panel_use_mathjax"
"""The function of ``panel.io.resources`` that decides whether a page loads MathJax for Panel's panes."""


def _models(roots: Iterable[Any]) -> Iterable[Any]:
    """Every Bokeh model under ``roots`` (models or documents)."""
    for root in roots:
        yield from (root.models if isinstance(root, Document) else root.references())


def needs_mathjax(roots: Iterable[Any]) -> bool:
    """Whether a Panel HTML model under ``roots`` would be typeset by MathJax in the browser: math not
    disabled and TeX between MathJax's default delimiters ($$...$$, \\[...\\], \\(...\\)) in its text."""
    from panel.models.markup import HTML

    return any(isinstance(m, HTML) and not m.disable_math and contains_tex_string(html.unescape(m.text or ""))
               for m in _models(roots))


def load_mathjax_only_for_tex() -> bool:
    """Make Panel add MathJax to a page only where :func:`needs_mathjax` says so (process-wide, idempotent).

    Returns whether the hook is in place; where Panel has no such predicate (a later version), nothing
    is changed and pages load MathJax as Panel decides.
    """
    from panel.io import resources

    if not callable(getattr(resources, PANEL_PREDICATE, None)):
        return False
    setattr(resources, PANEL_PREDICATE, needs_mathjax)
    return True


def leave_out_the_esm_shim() -> None:
    """Take Panel's ES-module shim off every page this process serves (idempotent).

    Only Panel's ESM components (``panel.models.esm.ReactiveESM`` and its subclasses) use it;
    ``tests/test_dashboard_page.py`` checks that no tab of the dashboard has one.
    """
    from panel.models.esm import ReactiveESM

    ReactiveESM.__javascript_raw__ = []


STATIC_HEADSTART_S = 0.25
"""How long a session built for a page that was already answered waits before its build (s): the
time this 2-core machine's server takes to send the page's scripts and styles (3.4 MB in 20 files,
six at a time, done 0.15-0.25 s after the HTML) when nothing else runs on its event loop."""


class StaticFilesFirst(Handler):
    """An application handler that holds back the build of a session made for an answered page request.

    Panel's ``--reuse-sessions warm`` creates that session from the page's HTTP request; a session
    created when a websocket connects (the first page, or a page whose session expired) is needed
    at once and is not held back.
    """

    def modify_document(self, doc: Document) -> None:
        """Nothing to add to the document (the app's own handler builds it)."""

    async def on_session_created(self, session_context: Any) -> None:
        """Wait :data:`STATIC_HEADSTART_S` before the build of a session made for an answered page request."""
        import panel as pn

        request = session_context.request
        if pn.config.reuse_sessions == "warm" and request is not None and not request.path.endswith("/ws"):
            await asyncio.sleep(STATIC_HEADSTART_S)


def serve_static_files_first(doc: Document | None) -> bool:
    """Add :class:`StaticFilesFirst` to the application serving ``doc`` (once per application).

    Returns whether the application has it; a document outside a server (a test, the page that
    ``panel serve --warm`` builds at start-up) has no application to add it to.
    """
    context = doc.session_context if doc is not None else None
    if context is None or context.server_context is None:
        return False
    application = context.server_context.application_context.application
    if not any(isinstance(h, StaticFilesFirst) for h in application.handlers):
        application.add(StaticFilesFirst())
    return True
