"""Dashboard entry point: ``panel serve app.py``.

Panel executes this file once per browser session, so every object built here
is private to that session (see wecviz/dashboard/session.py).
"""

import panel as pn

from wecviz.dashboard import create_app
from wecviz.dashboard.backend import single_threaded_torch

single_threaded_torch()  # sessions run in parallel; see the function's docstring
pn.extension("tabulator", sizing_mode="stretch_width", notifications=False)

create_app().servable()
