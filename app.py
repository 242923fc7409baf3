"""Dashboard entry point: ``panel serve app.py``.

Panel executes this file once per browser session, so every object built here
is private to that session (see wecviz/dashboard/session.py).
"""

import panel as pn

from wecviz.dashboard import serve_app
from wecviz.dashboard.backend import torch_single_threaded_for_process

torch_single_threaded_for_process()  # sessions run in parallel; see the function's docstring
pn.extension("tabulator", sizing_mode="stretch_width", notifications=False)

serve_app()
