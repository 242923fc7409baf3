"""What the served page loads: Bokeh's MathJax bundle only for a page that shows TeX.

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
"""

from __future__ import annotations

import html
from collections.abc import Iterable
from typing import Any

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
