"""Sidebar controls: plant, control, farm size, wave direction, site context and method."""

from __future__ import annotations

from typing import Any

import panel as pn
import param

from wecviz.dashboard import backend
from wecviz.dashboard.model import FarmModel
from wecviz.dashboard.style import html


def _site_options(model: FarmModel) -> dict[str, str]:
    opts = {backend.SITE_LABELS.get(s, s): s for s in backend.SITES}
    for name in model.custom_sites:
        if not name.startswith("_eval::"):
            opts[f"Uploaded: {name}"] = name
    return opts


class Controls(pn.viewable.Viewer):
    """Widgets bound to one session's FarmModel (sliders update on release)."""

    model = param.ClassSelector(class_=FarmModel, constant=True, doc="the session's state (FarmModel)")

    def __init__(self, model: FarmModel) -> None:
        super().__init__(model=model)
        slider = {"type": pn.widgets.FloatSlider, "throttled": True}
        self.plant = pn.Param(
            model, parameters=["radius", "aspect_ratio"], show_name=False, sizing_mode="stretch_width",
            widgets={"radius": {**slider, "label": "Radius R (m)", "format": "0.00"},
                     "aspect_ratio": {**slider, "label": "Aspect ratio AR = R/D (-)", "format": "0.00"}})
        self.draft = html(self._draft_html(), css_classes=["wv-derived"], margin=(0, 10))
        self.control = pn.widgets.RadioButtonGroup.from_param(
            model.param.control, options={"Farm-level B, K": "farm", "Device-level (table)": "device"},
            label="PTO control", sizing_mode="stretch_width")
        self.farm_pto = pn.Param(
            model, parameters=["pto_damping", "pto_stiffness"], show_name=False, sizing_mode="stretch_width",
            widgets={"pto_damping": {**slider, "label": "PTO damping B (N s/m)", "format": "0,0"},
                     "pto_stiffness": {**slider, "label": "PTO stiffness K (N/m)", "format": "0,0"}})
        self.pto_inputs = pn.Row(
            pn.widgets.FloatInput.from_param(model.param.pto_damping, name="B (N s/m)", step=5e3,
                                             sizing_mode="stretch_width"),
            pn.widgets.FloatInput.from_param(model.param.pto_stiffness, name="K (N/m)", step=1e3,
                                             sizing_mode="stretch_width"),
            sizing_mode="stretch_width", css_classes=["wv-pto-inputs"])
        self.farm_pto.visible = self.pto_inputs.visible = model.control == "farm"
        self.device_note = pn.pane.Markdown("Edit each WEC's B and K in the Layout tab's table.",
                                            visible=model.control == "device", css_classes=["wv-help"])
        self.farm = pn.Param(  # applied on release: the model (and the status, table, cards) follows the slider
            model, parameters=["n_wecs", "beta_deg"], show_name=False, sizing_mode="stretch_width",
            widgets={"n_wecs": {"type": pn.widgets.IntSlider, "throttled": True,
                                "name": f"Number of WECs (1–{backend.MAX_WECS})"},
                     "beta_deg": {**slider, "label": "Wave direction β (deg, 0 = +x)"}})
        self.layout = pn.widgets.Select(label="Prescribed layout", options=backend.prescribed_layouts(),
                                        value="near-symmetrical")
        self.apply_layout = pn.widgets.Button(label="Apply layout", on_click=self._on_apply_layout)
        self.site = pn.widgets.Select.from_param(model.param.site, label="Site", options=_site_options(model))
        self.scenario = pn.widgets.Select.from_param(
            model.param.scenario, label="Scenario", options={v: k for k, v in backend.SCENARIOS.items()})
        self.method = pn.widgets.Select.from_param(
            model.param.method, label="Hydrodynamics",
            options={backend.METHODS[k]: k for k in backend.available_methods()})
        self.auto_exact = pn.widgets.Checkbox.from_param(model.param.auto_exact,
                                                         label="Exact MS check in the background")
        model.param.watch(self._on_model, ["control", "radius", "aspect_ratio", "revision"])

    def _draft_html(self) -> str:
        return f"Draft D = R / AR = <b>{self.model.draft:.3f} m</b> (allowed 0.5–20 m)"

    def _on_model(self, *events: Any) -> None:
        self.draft.object = self._draft_html()
        self.farm_pto.visible = self.pto_inputs.visible = self.model.control == "farm"
        self.device_note.visible = self.model.control == "device"

    def _on_apply_layout(self, _: Any = None) -> None:
        self.model.apply_layout(self.layout.value)

    def refresh_sites(self) -> None:
        """Re-list sites after an upload."""
        self.site.options = _site_options(self.model)

    def __panel__(self) -> pn.viewable.Viewable:
        """The sidebar column."""
        h = lambda text: html(f'<div class="wv-section">{text}</div>', margin=(8, 10, 0, 10))
        return pn.Column(
            h("Site and method"), self.site, self.scenario, self.method, self.auto_exact,
            h("Plant"), self.plant, self.draft,
            h("Control"), self.control, self.farm_pto, self.pto_inputs, self.device_note,
            h("Farm"), self.farm, self.layout, self.apply_layout,
            sizing_mode="stretch_width")
