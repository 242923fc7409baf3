"""Dashboard entry point: ``panel serve app.py``.

Panel executes this file once per browser session, so every object built here
is private to that session.
"""

import panel as pn

pn.extension(sizing_mode="stretch_width")

pn.template.FastListTemplate(
    title="wecviz: wave energy converter farm design",
    main=[pn.pane.Markdown("The dashboard is being built; see the README.")],
).servable()
