"""Neural-network surrogates of the one- and two-body MS terms (SM-MBE): inference and loading.

Six committees of K torch MLPs (bootstrap resamples, different initialisations), each
predicting a whole frequency vector on the training grid (64 points on 0.3-2.0 rad/s);
predictions are interpolated (cubic spline, linear in the outputs) to the caller's grid
and then turned into physical quantities. Targets are non-dimensional and, for the
pair terms, have the fast propagation phase and the (k0 L) decay factored out, so the
networks learn slowly varying functions (see docs/surrogates.md):

==============  ====================================  ================================================
family          inputs                                target t (complex ones as [Re, Im] blocks)
==============  ====================================  ================================================
``single_a``    log R, log D                          A1 / (rho pi R^3)
``single_b``    log R, log D                          B1 / (omega rho pi R^3)
``single_f``    log R, log D                          F1 / (rho g pi R^2)
``pair_self``   log R, log D, log(L - 2R)             (i dA - dB/omega)/(rho pi R^3) (1 + kL) e^{-2ikL},
                                                      dA = A_pp^(pq) - A1, dB = B_pp^(pq) - B1
``pair_cross``  log R, log D, log(L - 2R)             (i A_pq - B_pq/omega)/(rho pi R^3) sqrt(1 + kL) e^{-ikL}
``pair_exc``    log R, log D, log(L - 2R), cos psi    (f_p - F1)/(rho g pi R^2) sqrt(1 + kL) e^{-ikL(1 + cos psi)}
==============  ====================================  ================================================

Inputs are clamped to the training box. Beyond the largest trained centre distance L_b the pair
terms are continued from their value at L_b by the far-field law of :mod:`wecviz.hydro.farfield`
(continuous at L_b). Pair terms are evaluated in chunks of pair columns whose working memory
stays within :data:`PAIR_CHUNK_BYTES`.

Weights are stored with safetensors (no pickle) next to ``manifest.json``, which records
their SHA-256: a tampered or malformed file raises :class:`SurrogateLoadError`.

Distilled students (``student.safetensors``, the manifest's ``student`` entry; trained by
:mod:`wecviz.learn.distill`): one network per family reproducing the committee mean, with the
same inputs, outputs and checks (:func:`load_student`, :func:`load_student_terms`); only the GA's
fast path uses them (:func:`wecviz.hydro.providers.get_fast_provider`).

Public API: :func:`load_models`, :func:`load_default_terms`, :func:`load_student_terms`, :class:`SurrogateTerms`
(an :class:`wecviz.hydro.mbe.MBETerms`: ``single``, ``pair``, ``members()``, ``spread``),
and the target transforms used by training (:func:`single_targets`, :func:`pair_targets`).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wecviz.arrays import Workspace
from wecviz.conventions import Environment
from wecviz.files import atomic_path, write_text_atomic
from wecviz.hydro.farfield import continuation
from wecviz.hydro.mbe import PairTerms
from wecviz.resources import data_path
from wecviz.waves import wavenumber

FORMAT = "wecviz-surrogate/1"
"""Manifest ``format`` value understood by this loader."""

SINGLE_FAMILIES = ("single_a", "single_b", "single_f")
PAIR_FAMILIES = ("pair_self", "pair_cross", "pair_exc")
FAMILIES = SINGLE_FAMILIES + PAIR_FAMILIES
N_INPUTS = {"single_a": 2, "single_b": 2, "single_f": 2, "pair_self": 3, "pair_cross": 3, "pair_exc": 4}
COMPLEX = {"single_a": False, "single_b": False, "single_f": True, "pair_self": True, "pair_cross": True,
           "pair_exc": True}

DEFAULT_MODEL_DIR = data_path("models")
"""Shipped models (override with the ``WECVIZ_MODELS`` environment variable)."""


class SurrogateLoadError(RuntimeError):
    """The surrogate files are missing, malformed, tampered with or incompatible."""


# --- target transforms (one definition, used by training forward and inference backward) -----


def _factor(kind: str, k: Any, L: Any, cos_psi: Any, xp: Any, boundary: Any = None) -> tuple[Any, Any]:
    """(Re, Im) of the complex multiplier m with physical_nondim = t * m for a pair family.

    ``k`` (nw,) rad/m; ``L`` and ``cos_psi`` (..., 1) broadcastable; returns (..., nw). With a
    ``boundary`` distance L_b (m, broadcastable), beyond it m(L_b) times the far-field law of
    :func:`wecviz.hydro.farfield.continuation` (t is then the network's value at L_b); when no
    distance exceeds L_b (every 5-WEC layout of the Table 1 box) the law, exactly 1, is skipped.
    """
    amp, c, s = _multiplier(kind, k, L, cos_psi, xp, boundary)
    return amp * c, amp * s


@dataclass(frozen=True)
class TransformBuffers:
    """(..., nw) float32 torch buffers the transforms compute into (no autograd), from a :class:`Workspace`.

    ``kl``, ``amp``, ``phase``, ``c``, ``s``: the multiplier's temporaries; ``re``, ``im``: the result.
    Without buffers (None) every function below allocates its results (numpy, autograd).
    """

    kl: Any
    amp: Any
    phase: Any
    c: Any
    s: Any
    re: Any
    im: Any

    @classmethod
    def of(cls, workspace: Workspace, shape: tuple[int, ...], re: Any, im: Any) -> TransformBuffers:
        """The temporaries of ``shape`` from ``workspace`` (shared by every call), results into ``re``, ``im``."""
        import torch

        return cls(*(workspace.get(f"transform.{name}", shape, torch.float32) for name in ("kl", "amp", "phase", "c", "s")),
                   re, im)


def _multiplier(kind: str, k: Any, L: Any, cos_psi: Any, xp: Any, boundary: Any = None,
                out: TransformBuffers | None = None) -> tuple[Any, Any, Any]:
    """m of :func:`_factor` as amp (c + i s): amplitude and unit phasor, (..., nw) each (into ``out``)."""
    beyond = boundary is not None and bool((L > boundary).any())
    if beyond:
        out = None  # the far-field branch (no 5-WEC layout of the Table 1 box) allocates
    amp, phase = _amplitude_phase(kind, k, xp.minimum(L, boundary) if beyond else L, cos_psi, xp, out)
    c, s = _cos_sin(phase, xp, out)
    if not beyond:
        return amp, c, s
    # times the far-field law, exactly (1, 0) within L_b: those entries keep c and s bit for bit
    cr, ci = continuation(kind, k, L, boundary, cos_psi, xp)
    return amp, c * cr - s * ci, c * ci + s * cr


def _cos_sin(phase: Any, xp: Any, out: TransformBuffers | None = None) -> tuple[Any, Any]:
    """(cos, sin) of a phase (rad), into ``out.c``, ``out.s`` when given.

    A float32 torch tensor outside autograd goes through numpy's float32 SIMD kernels on the same
    memory (about 2.5x faster than torch's on this CPU: 0.13 against 0.33 ms per 160 000 values;
    both within about 1 ulp); numpy arrays and tensors that need gradients use their own library.
    """
    if xp is np or phase.requires_grad or phase.dtype != xp.float32:
        return xp.cos(phase, out=None if out is None else out.c), xp.sin(phase, out=None if out is None else out.s)
    c, s = (xp.empty_like(phase) for _ in range(2)) if out is None else (out.c, out.s)
    values = phase.numpy()
    np.cos(values, out=c.numpy())
    np.sin(values, out=s.numpy())
    return c, s


def _amplitude_phase(kind: str, k: Any, L: Any, cos_psi: Any, xp: Any, out: TransformBuffers | None = None
                     ) -> tuple[Any, Any]:
    """m = amp e^{i phase} inside the training range: (amp, phase), (..., nw) each (into ``out``)."""
    kl, amp, phase = (None, None, None) if out is None else (out.kl, out.amp, out.phase)
    kL = xp.multiply(L, k, out=kl)
    if kind == "pair_self":
        return xp.reciprocal(xp.add(kL, 1.0, out=amp), out=amp), xp.multiply(kL, 2.0, out=phase)
    if kind == "pair_cross":
        return _rsqrt(xp.add(kL, 1.0, out=amp), xp, amp), kL
    if kind == "pair_exc":
        return _rsqrt(xp.add(kL, 1.0, out=amp), xp, amp), xp.multiply(kL, 1.0 + cos_psi, out=phase)
    raise ValueError(f"unknown pair family {kind!r}")


def _rsqrt(x: Any, xp: Any, out: Any = None) -> Any:
    """1 / sqrt(x) (into ``out``): torch's ``rsqrt`` in one pass, numpy's ``reciprocal`` of ``sqrt``."""
    if xp is np:
        return np.reciprocal(np.sqrt(x, out=out), out=out)
    return xp.rsqrt(x, out=out)


def _scaled_product(kind: str, tr: Any, ti: Any, k: Any, L: Any, cos_psi: Any, scale: Any, xp: Any,
                    boundary: Any, out: TransformBuffers | None = None, multiplier: tuple[Any, Any, Any] | None = None
                    ) -> tuple[Any, Any]:
    """(Re, Im) of scale t m (m of :func:`_factor`), the scale folded into the amplitude (fewer passes).

    With ``out`` the same operations in the same order write into its buffers (bit for bit the
    allocating result); the result is then (``out.re``, ``out.im``). ``multiplier``: m as (amp, c, s)
    when already known (:func:`_squared`; its amplitude is then overwritten when it is ``out.amp``).
    """
    o = out if out is not None else TransformBuffers(*(None,) * 7)
    amp, c, s = _multiplier(kind, k, L, cos_psi, xp, boundary, out) if multiplier is None else multiplier
    gain = xp.multiply(amp, scale, out=o.amp if o.amp is amp else None)
    re = xp.multiply(gain, _product_sum(tr, c, ti, s, -1.0, xp, o.re), out=o.re)
    im = xp.multiply(gain, _product_sum(tr, s, ti, c, 1.0, xp, o.im), out=o.im)
    return re, im


def _squared(amp: Any, c: Any, s: Any, xp: Any, out: TransformBuffers | None = None) -> tuple[Any, Any, Any]:
    """m^2 as (amp^2, c^2 - s^2, 2 c s) for m = amp (c + i s) (into ``out.amp``, ``out.c``, ``out.s``).

    ``pair_self``'s multiplier is the square of ``pair_cross``'s at the same distance (1/(1 + kL) e^{2ikL}
    inside the training range, and the far-field law's round trip beyond it): no second cos and sin.
    """
    o = out if out is not None else TransformBuffers(*(None,) * 7)
    cs = xp.multiply(c, s, out=o.s)
    return (xp.multiply(amp, amp, out=o.amp), _product_sum(c, c, s, s, -1.0, xp, o.c),
            xp.multiply(cs, 2.0, out=o.s))


def _shared_multipliers(k: Any, L: Any, boundaries: dict[str, Any], buffers: dict[str, TransformBuffers | None]
                        ) -> dict[str, tuple[Any, Any, Any] | None]:
    """Each radiation family's multiplier (amp, c, s) at the distances ``L``, or None for one to compute itself.

    With both ``pair_cross`` and ``pair_self`` at the same boundary (torch), ``pair_self``'s is the square of
    ``pair_cross``'s (:func:`_squared`), each into its family's ``buffers``.
    """
    import torch

    out: dict[str, tuple[Any, Any, Any] | None] = dict.fromkeys(boundaries)
    if {"pair_self", "pair_cross"} <= set(boundaries) and torch.equal(boundaries["pair_self"], boundaries["pair_cross"]):
        cross = _multiplier("pair_cross", k, L, None, torch, boundaries["pair_cross"], buffers["pair_cross"])
        out |= {"pair_cross": cross, "pair_self": _squared(*cross, torch, buffers["pair_self"])}
    return out


def _product_sum(a: Any, b: Any, c: Any, d: Any, sign: float, xp: Any, out: Any = None) -> Any:
    """a b + sign c d (elementwise; into ``out``): torch by one multiply and one ``addcmul`` (two passes, not three)."""
    if xp is np:
        return xp.add(a * b, sign * (c * d), out=out)
    return xp.addcmul(xp.multiply(a, b, out=out), c, d, value=sign, out=out)


def radiation_from_targets(family: str, tr: Any, ti: Any, k: Any, L: Any, omega: Any, scale_a: Any,
                           xp: Any = np, boundary: Any = None, out: TransformBuffers | None = None,
                           multiplier: tuple[Any, Any, Any] | None = None) -> tuple[Any, Any]:
    """Inverse transform of ``pair_self`` / ``pair_cross``: (A kg, B N s/m) from target (Re, Im).

    For ``pair_self`` these are the corrections A_pp^(pq) - A1 and B_pp^(pq) - B1. ``scale_a`` is
    rho pi R^3 (broadcastable); ``k``, ``omega`` (nw,) on the target grid; ``L`` broadcastable;
    ``boundary``: far-field continuation beyond this distance (m), see :func:`_factor`; ``out``:
    torch buffers to compute into (A in ``out.im``, B in ``out.re``); ``multiplier``: as :func:`_scaled_product`.
    """
    zr, zi = _scaled_product(family, tr, ti, k, L, None, scale_a, xp, boundary, out, multiplier)  # z = i A_n - B_n / omega, scaled
    return zi, xp.multiply(zr, -omega, out=None if out is None else zr)


def excitation_from_targets(tr: Any, ti: Any, k: Any, L: Any, cos_psi: Any, scale_f: Any, xp: Any = np,
                            boundary: Any = None, out: TransformBuffers | None = None, result: Any = None) -> Any:
    """Inverse transform of ``pair_exc``: the correction f_p^(pq) - F1 (complex N/m, phased at p).

    ``boundary``: far-field continuation beyond this distance (m), see :func:`_factor`; torch only:
    ``out`` buffers for the transform, ``result`` a complex tensor (or view) to write into.
    """
    re, im = _scaled_product("pair_exc", tr, ti, k, L, cos_psi, scale_f, xp, boundary, out)
    return xp.complex(re, im, out=result) if xp is not np else re + 1j * im


def single_targets(radius: NDArray, omega: NDArray, A1: NDArray, B1: NDArray, F1: NDArray,
                   env: Environment = Environment()) -> dict[str, NDArray]:
    """Training targets of the one-body families from physical (A1, B1, F1) (n, nw)."""
    r = np.asarray(radius, float)[:, None]
    w = np.asarray(omega, float)[None, :]
    sa = env.rho * math.pi * r**3
    sf = env.rho * env.g * math.pi * r**2
    f = np.asarray(F1) / sf
    return {"single_a": np.asarray(A1) / sa, "single_b": np.asarray(B1) / (w * sa),
            "single_f": np.concatenate([f.real, f.imag], axis=1)}


def pair_targets(radius: NDArray, distance: NDArray, omega: NDArray, A1: NDArray, B1: NDArray, F1: NDArray,
                 a_self: NDArray, a_cross: NDArray, b_self: NDArray, b_cross: NDArray,
                 psi: NDArray, f_self: NDArray, env: Environment = Environment()) -> dict[str, NDArray]:
    """Training targets of the pair families.

    Args:
        radius, distance: (n,) R and L (m) per pair sample; A1, B1, F1: (n, nw) one-body terms
            of the sample's plant; a_self.. b_cross: (n, nw); psi: (n, na) rad; f_self: (n, na, nw).

    Returns:
        ``pair_self``, ``pair_cross``: (n, 2 nw); ``pair_exc``: (n, na, 2 nw).
    """
    w = np.asarray(omega, float)
    k = wavenumber(w, env.depth, env.g)
    r = np.asarray(radius, float)[:, None]
    L = np.asarray(distance, float)[:, None]
    sa = env.rho * math.pi * r**3
    sf = env.rho * env.g * math.pi * r**2
    out = {}
    d_self = (1j * (a_self - A1) - (b_self - B1) / w) / sa
    d_cross = (1j * a_cross - b_cross / w) / sa
    for name, z in (("pair_self", d_self), ("pair_cross", d_cross)):
        mr, mi = _factor(name, k, L, None, np)
        t = z / (mr + 1j * mi)
        out[name] = np.concatenate([t.real, t.imag], axis=1)
    z = (f_self - F1[:, None, :]) / sf[:, :, None]
    mr, mi = _factor("pair_exc", k, L[:, :, None], np.cos(psi)[:, :, None], np)
    t = z / (mr + 1j * mi)
    out["pair_exc"] = np.concatenate([t.real, t.imag], axis=2)
    return out


def family_inputs(family: str, radius: Any, draft: Any, distance: Any = None, psi: Any = None, xp: Any = np) -> Any:
    """Raw (unscaled) network inputs (..., n_in) of a family (numpy or torch)."""
    lr, ld = xp.log(radius), xp.log(draft)
    cols = [lr, ld]
    if family in PAIR_FAMILIES:
        gap = distance - 2.0 * radius
        cols.append(xp.log(xp.clip(gap, 1e-3, None) if xp is np else xp.clamp(gap, min=1e-3)))
    if family == "pair_exc":
        cols.append(xp.cos(psi))
    return xp.stack(cols, -1)


def scale_inputs(x: Any, lo: Any, hi: Any) -> Any:
    """Raw network inputs (torch, (..., n_in)) clamped to the input box [lo, hi], then mapped to [-1, 1]."""
    import torch

    return (torch.maximum(torch.minimum(x, hi), lo) - lo) * (2.0 / (hi - lo)) - 1.0


# --- committees --------------------------------------------------------------------------------


@dataclass
class Committee:
    """K MLPs with identical architecture, evaluated together (torch, float32).

    Attributes:
        weights, biases: per layer (K, n_in, n_out) and (K, 1, n_out).
        x_lo, x_hi: (n_in,) input box (raw inputs are clamped to it, then mapped to [-1, 1]).
        y_mean, y_scale: (n_out,) output standardisation.
        activation: "silu" or "tanh".
    """

    weights: list[Any]
    biases: list[Any]
    x_lo: Any
    x_hi: Any
    y_mean: Any
    y_scale: Any
    activation: str = "silu"

    @property
    def members(self) -> int:
        return int(self.weights[0].shape[0])

    def standardised(self, x: Any, member: int | slice | None = None) -> Any:
        """Network output in standardised units, (K, N, n_out) (or (k, N, n_out) for the members selected).

        ``member``: one member (int), a slice of members, or None for all.
        """
        import torch

        Ws, bs = self._layers(member)
        return torch.baddbmm(bs[-1], self.hidden(x, member), Ws[-1])

    def _layers(self, member: int | slice | None) -> tuple[list[Any], list[Any]]:
        if member is None:
            return self.weights, self.biases
        sel = slice(member, member + 1) if isinstance(member, int) else member
        return [W[sel] for W in self.weights], [b[sel] for b in self.biases]

    def hidden(self, x: Any, member: int | slice | None = None) -> Any:
        """(k, N, H) activations that feed the last (linear) layer of the members selected."""
        import torch

        act = torch.nn.functional.silu if self.activation == "silu" else torch.tanh
        Ws, bs = self._layers(member)
        h = scale_inputs(x, self.x_lo, self.x_hi)
        if len(Ws) == 1:
            return h.expand(Ws[0].shape[0], *h.shape)
        h = torch.baddbmm(bs[0], h.expand(Ws[0].shape[0], *h.shape), Ws[0])
        for W, b in zip(Ws[1:-1], bs[1:-1]):
            h = torch.baddbmm(b, act(h), W)
        return act(h)

    @classmethod
    def stacked_hidden(cls, committees: list[Committee], member: int | slice | None = None) -> Committee | None:
        """The hidden layers of several committees' selected members as one committee (no output layer), or None.

        For families evaluated on the same raw inputs: :meth:`hidden` of the result is theirs side by
        side along the member axis, in one pass per layer. None when their input boxes, activations or
        hidden layer shapes differ.
        """
        import torch

        first = committees[0]
        if not all(c.activation == first.activation and len(c.weights) == len(first.weights)
                   and bool((c.x_lo == first.x_lo).all()) and bool((c.x_hi == first.x_hi).all())
                   and all(W.shape[1:] == V.shape[1:] for W, V in zip(c.weights[:-1], first.weights[:-1]))
                   for c in committees):
            return None
        layers = [c._layers(member) for c in committees]
        Ws = [torch.cat([Ws[i] for Ws, _ in layers]) for i in range(len(first.weights) - 1)]
        bs = [torch.cat([bs[i] for _, bs in layers]) for i in range(len(first.weights) - 1)]
        members, hidden = Ws[-1].shape[0], Ws[-1].shape[2]
        return cls(Ws + [torch.empty(members, hidden, 0)], bs + [torch.empty(members, 1, 0)], first.x_lo, first.x_hi,
                   torch.empty(0), torch.empty(0), first.activation)

    def folded_mean(self, S: Any, member: int | slice | None = None) -> tuple[Any, Any]:
        """The last layer, output scaling, member mean and a linear map S (n_src, nw) in one.

        Returns (W (k H, parts nw), b (parts nw,)) with mean-over-members targets times S equal to
        ``hidden`` arranged (N, k H) times W plus b; parts = 2 for complex families (Re, Im blocks).
        """
        Ws, bs = self._layers(member)
        k, H, n_out = Ws[-1].shape
        n_src, nw = S.shape
        parts = n_out // n_src
        W = ((Ws[-1] * self.y_scale).reshape(k, H, parts, n_src) @ S).reshape(k * H, parts * nw) / k
        b = ((bs[-1].mean(0)[0] * self.y_scale + self.y_mean).reshape(parts, n_src) @ S).reshape(-1)
        return W, b

    def __call__(self, x: Any, member: int | slice | None = None) -> Any:
        """Targets (K, N, n_out) in physical target units."""
        return self.standardised(x, member) * self.y_scale + self.y_mean

    def tensors(self, prefix: str) -> dict[str, Any]:
        out = {f"{prefix}.x_lo": self.x_lo, f"{prefix}.x_hi": self.x_hi, f"{prefix}.y_mean": self.y_mean,
               f"{prefix}.y_scale": self.y_scale}
        for i, (W, b) in enumerate(zip(self.weights, self.biases)):
            out[f"{prefix}.W{i}"] = W
            out[f"{prefix}.b{i}"] = b
        return out


@dataclass
class SurrogateModels:
    """All committees, the training grid and the manifest."""

    committees: dict[str, Committee]
    omega: NDArray
    manifest: dict[str, Any]
    env: Environment = field(default_factory=Environment)

    @property
    def members(self) -> int:
        return min(c.members for c in self.committees.values())


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _write_weights(models: SurrogateModels, path: Path) -> dict[str, Any]:
    """Write the committees and grid of ``models`` to ``path`` (safetensors); returns the families' manifest entry."""
    import torch
    from safetensors.torch import save_file

    tensors: dict[str, Any] = {"omega": torch.as_tensor(np.asarray(models.omega, np.float64))}
    fams = {}
    for name, c in models.committees.items():
        tensors.update({k: v.detach().contiguous().cpu() for k, v in c.tensors(name).items()})
        fams[name] = {"members": c.members, "layers": len(c.weights), "activation": c.activation,
                      "n_inputs": int(c.weights[0].shape[1]), "n_outputs": int(c.weights[-1].shape[2]),
                      "hidden": int(c.weights[0].shape[2])}
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp))
    return fams


def save_models(models: SurrogateModels, directory: Path, extra_manifest: dict[str, Any] | None = None) -> Path:
    """Write ``surrogate.safetensors`` and ``manifest.json`` (with the weights' SHA-256).

    The new manifest has no ``student`` entry: a student distilled from earlier committees no
    longer applies (rerun ``wecviz distill``).
    """
    directory = Path(directory)
    path = directory / "surrogate.safetensors"
    fams = _write_weights(models, path)
    manifest = {k: v for k, v in models.manifest.items() if k != "student"}
    manifest.update(extra_manifest or {})
    manifest.update({"format": FORMAT, "weights": path.name, "sha256": _sha256(path), "families": fams,
                     "omega": [float(v) for v in models.omega],
                     "environment": {"rho": models.env.rho, "g": models.env.g, "depth": models.env.depth}})
    write_text_atomic(directory / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    return path


STUDENT_WEIGHTS = "student.safetensors"
"""File name of the distilled students next to the committees."""


def save_student(student: SurrogateModels, directory: str | Path | None = None,
                 info: dict[str, Any] | None = None) -> Path:
    """Write the students to ``student.safetensors`` and record them as the manifest's ``student`` entry.

    The entry holds the file name, its SHA-256, the committees' SHA-256 (``teacher_sha256``), the
    families' shapes and ``info`` (training configuration, errors). The committees are not touched.
    """
    directory = _model_dir(directory)
    manifest = _read_manifest(directory)
    path = directory / STUDENT_WEIGHTS
    fams = _write_weights(student, path)
    manifest["student"] = {**(info or {}), "weights": path.name, "sha256": _sha256(path),
                           "teacher_sha256": manifest.get("sha256"), "families": fams}
    write_text_atomic(directory / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    return path


def _model_dir(directory: str | Path | None) -> Path:
    return Path(directory or os.environ.get("WECVIZ_MODELS") or DEFAULT_MODEL_DIR)


def _read_manifest(directory: Path) -> dict[str, Any]:
    mpath = directory / "manifest.json"
    if not mpath.exists():
        raise SurrogateLoadError(f"no surrogate manifest at {mpath}; run `wecviz train` or use --method ms-mbe")
    try:
        manifest = json.loads(mpath.read_text())
    except ValueError as exc:
        raise SurrogateLoadError(f"{mpath}: malformed JSON ({exc})") from exc
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise SurrogateLoadError(f"{mpath}: format must be {FORMAT!r}, got {manifest.get('format') if isinstance(manifest, dict) else manifest!r}")
    return manifest


def _read_committees(directory: Path, entry: dict[str, Any], where: str, families: tuple[str, ...] = FAMILIES
                     ) -> tuple[dict[str, Committee], NDArray]:
    """The verified committees of ``families`` and the training grid of one weights file named by a manifest ``entry``.

    ``entry`` holds ``weights`` (file name), ``sha256`` and ``families`` (per family ``layers``,
    ``activation``); ``where`` names the entry in error messages.
    """
    from safetensors import SafetensorError
    from safetensors.torch import load as st_load

    wpath = directory / Path(str(entry.get("weights", "surrogate.safetensors"))).name
    if not wpath.exists():
        raise SurrogateLoadError(f"missing weights file {wpath}")
    digest = _sha256(wpath)
    if digest != entry.get("sha256"):
        raise SurrogateLoadError(f"{wpath}: SHA-256 {digest[:12]}... does not match the manifest "
                                 f"({str(entry.get('sha256'))[:12]}...): the weights were modified or corrupted")
    try:
        tensors = st_load(wpath.read_bytes())
    except (SafetensorError, ValueError, RuntimeError) as exc:
        raise SurrogateLoadError(f"{wpath}: not a valid safetensors file ({exc})") from exc
    fams = entry.get("families", {})
    committees = {}
    for name in families:
        meta = fams.get(name) if isinstance(fams, dict) else None
        if meta is None:
            raise SurrogateLoadError(f"{where}: family {name!r} missing")
        try:
            nl = int(meta["layers"])
            W = [tensors[f"{name}.W{i}"].float() for i in range(nl)]
            b = [tensors[f"{name}.b{i}"].float() for i in range(nl)]
            c = Committee(W, b, tensors[f"{name}.x_lo"].float(), tensors[f"{name}.x_hi"].float(),
                          tensors[f"{name}.y_mean"].float(), tensors[f"{name}.y_scale"].float(),
                          str(meta.get("activation", "silu")))
        except KeyError as exc:
            raise SurrogateLoadError(f"{wpath}: tensor {exc} missing for family {name!r}") from exc
        _check_committee(name, c, wpath)
        committees[name] = c
    omega = tensors.get("omega")
    if omega is None or omega.ndim != 1 or omega.numel() < 4:
        raise SurrogateLoadError(f"{wpath}: training frequency grid 'omega' missing or malformed")
    omega_np = omega.double().numpy()
    nw = omega_np.size
    for name, c in committees.items():
        want = (2 if COMPLEX[name] else 1) * nw
        if c.weights[-1].shape[2] != want:
            raise SurrogateLoadError(f"{wpath}: family {name!r} has {c.weights[-1].shape[2]} outputs, expected {want}")
    return committees, omega_np


def _environment(manifest: dict[str, Any]) -> Environment:
    env_d = manifest.get("environment", {})
    return Environment(**env_d) if env_d else Environment()


def load_models(directory: str | Path | None = None) -> SurrogateModels:
    """Load and verify the committees (safetensors, never pickle).

    Raises:
        SurrogateLoadError: missing files, a manifest of another format, a SHA-256 mismatch
            (tampered weights), a malformed safetensors file or missing/mis-shaped tensors.
    """
    directory = _model_dir(directory)
    manifest = _read_manifest(directory)
    committees, omega = _read_committees(directory, manifest, str(directory / "manifest.json"))
    return SurrogateModels(committees, omega, manifest, _environment(manifest))


def load_student(directory: str | Path | None = None) -> SurrogateModels | None:
    """The committees with their distilled students in place (manifest entry ``student``), or None without students.

    A student is one network (a :class:`Committee` of one member) trained on the committee mean
    of its family (:mod:`wecviz.learn.distill`), with the committee's input box, output
    standardisation and training grid; the families without a student keep their committee.
    Verified like :func:`load_models` (safetensors, SHA-256, shapes), and the students must belong
    to these committees: the entry's ``teacher_sha256`` is the committees' weights hash.
    ``manifest`` of the result is the ``student`` entry.

    Raises:
        SurrogateLoadError: as :func:`load_models`, or students of other committees (retrain them
            with ``wecviz distill``), or ones whose grid, input box or output scaling differ from
            their teachers'.
    """
    directory = _model_dir(directory)
    teacher = load_models(directory)
    entry = teacher.manifest.get("student")
    if entry is None:
        return None
    where = f"{directory / 'manifest.json'}: student"
    fams = entry.get("families") if isinstance(entry, dict) else None
    if not isinstance(fams, dict) or not fams or not set(fams) <= set(FAMILIES):
        raise SurrogateLoadError(f"{where}: must be an object whose 'families' name some of {', '.join(FAMILIES)}")
    if entry.get("teacher_sha256") != teacher.manifest.get("sha256"):
        raise SurrogateLoadError(f"{where}: distilled from other committees (teacher SHA-256 "
                                 f"{str(entry.get('teacher_sha256'))[:12]}..., committees "
                                 f"{str(teacher.manifest.get('sha256'))[:12]}...); rerun `wecviz distill`")
    students, omega = _read_committees(directory, entry, where, tuple(f for f in FAMILIES if f in fams))
    if omega.shape != teacher.omega.shape or not np.allclose(omega, teacher.omega, rtol=1e-12, atol=0.0):
        raise SurrogateLoadError(f"{where}: training grid differs from the committees' grid")
    for name, c in students.items():
        t = teacher.committees[name]
        if not all(bool((a == b).all()) for a, b in ((c.x_lo, t.x_lo), (c.x_hi, t.x_hi), (c.y_mean, t.y_mean),
                                                    (c.y_scale, t.y_scale))):
            raise SurrogateLoadError(f"{where}: family {name!r} has another input box or output scaling than its committee")
    return SurrogateModels(teacher.committees | students, omega, entry, teacher.env)


def _check_committee(name: str, c: Committee, path: Path) -> None:
    K = c.weights[0].shape[0]
    if c.weights[0].shape[1] != N_INPUTS[name]:
        raise SurrogateLoadError(f"{path}: family {name!r} expects {N_INPUTS[name]} inputs, "
                                 f"weights have {c.weights[0].shape[1]}")
    for i, (W, b) in enumerate(zip(c.weights, c.biases)):
        if W.ndim != 3 or W.shape[0] != K or b.shape != (K, 1, W.shape[2]):
            raise SurrogateLoadError(f"{path}: family {name!r} layer {i} has malformed shapes "
                                     f"{tuple(W.shape)} / {tuple(b.shape)}")
        if i and W.shape[1] != c.weights[i - 1].shape[2]:
            raise SurrogateLoadError(f"{path}: family {name!r} layer {i} does not chain")
    for t in (c.x_lo, c.x_hi):
        if t.shape != (N_INPUTS[name],):
            raise SurrogateLoadError(f"{path}: family {name!r} input box has shape {tuple(t.shape)}")
    n_out = c.weights[-1].shape[2]
    if c.y_mean.shape != (n_out,) or c.y_scale.shape != (n_out,):
        raise SurrogateLoadError(f"{path}: family {name!r} output scaling has the wrong shape")
    for t in c.weights + c.biases + [c.x_lo, c.x_hi, c.y_mean, c.y_scale]:
        if not bool(t.isfinite().all()):
            raise SurrogateLoadError(f"{path}: family {name!r} has non-finite parameters")


# --- the MBE terms provider --------------------------------------------------------------------


def spline_matrix(src: NDArray, dst: NDArray) -> NDArray:
    """(len(dst), len(src)) cubic-spline (not-a-knot) interpolation matrix."""
    from scipy.interpolate import CubicSpline

    return CubicSpline(src, np.eye(src.size), axis=0)(dst)


def _unordered_columns(L: Any) -> tuple[Any, Any]:
    """(columns of the unordered pairs, index mapping every column to one of them) or (all, None).

    Applies when the K = n (n - 1) columns are the ordered pairs (p, q), p != q, in
    :func:`wecviz.hydro.mbe.pair_geometry` order and L_pq == L_qp exactly; otherwise every
    column is evaluated.
    """
    K = L.shape[-1]
    n = int(round((1 + math.sqrt(1 + 4 * K)) / 2))
    if K < 2 or n * (n - 1) != K:
        return slice(None), None
    first, partner, back = _pair_columns(n)
    if not bool((L.index_select(-1, first) == L.index_select(-1, partner)).all()):
        return slice(None), None
    return first, back


@functools.lru_cache(maxsize=16)
def _pair_columns(n: int) -> tuple[Any, Any, Any]:
    """For the n (n - 1) ordered pairs of :func:`wecviz.hydro.mbe.pair_geometry`: (column of (p, q), p < q;
    column of its partner (q, p); the unordered pair of every column), as int64 tensors (built once per n)."""
    import torch

    order = [(p, q) for p in range(n) for q in range(n) if p != q]
    pos = {pq: i for i, pq in enumerate(order)}
    first = [pos[(p, q)] for p, q in order if p < q]
    partner = [pos[(q, p)] for p, q in order if p < q]
    u = {pq: j for j, pq in enumerate((p, q) for p, q in order if p < q)}
    back = [u[(min(p, q), max(p, q))] for p, q in order]
    return tuple(torch.as_tensor(v, dtype=torch.int64) for v in (first, partner, back))


def _joined(parts: list[Any]) -> Any:
    """The chunks of pair columns (..., c, nw) side by side (the one chunk itself, uncopied)."""
    import torch

    return parts[0] if len(parts) == 1 else torch.cat(parts, -2)


PAIR_CHUNK_BYTES = 64 * 2**20
"""Working-memory budget of one chunk of pair terms (network activations and transforms), bytes."""

TRANSFORM_TEMPORARIES = 16
"""(rows, nw) float32 temporaries alive at once in the target transforms (measured upper bound)."""


class SurrogateTerms:
    """SM-MBE one- and two-body terms from the committees (an :class:`~wecviz.hydro.mbe.MBETerms`).

    ``single`` / ``pair`` return the committee mean, as numpy arrays for numpy inputs (float32 /
    complex64: the networks' precision, far below their error; the last ``single`` result is
    reused for the same plants) or as differentiable torch tensors (float64/complex128) for
    torch inputs. ``members()`` returns one
    terms object per committee member (for uncertainty propagation); ``spread(...)`` gives the
    committee standard deviation of every term. Both always use the whole committee.

    Args:
        models: loaded committees (:func:`load_models`).
        env: fluid and depth; ``g`` and ``depth`` must be the training ones (rho scales out).
        member: restrict to one committee member (used by :meth:`members`).
        mean_members: the mean of ``single`` / ``pair`` over the first ``mean_members`` members
            only (1 to K; None = all K): a cheaper mean for the optimiser (:meth:`with_mean_members`).

    Attributes:
        chunk_bytes: working-memory budget of one chunk of pair terms (bytes, default
            :data:`PAIR_CHUNK_BYTES`); results do not depend on it.
    """

    name = "sm-mbe"

    def __init__(self, models: SurrogateModels, env: Environment = Environment(), member: int | None = None,
                 mean_members: int | None = None):
        if not (math.isclose(env.depth, models.env.depth) and math.isclose(env.g, models.env.g)):
            raise ValueError(f"the surrogates were trained for depth = {models.env.depth} m and g = {models.env.g} "
                             f"m/s^2; got depth = {env.depth} m, g = {env.g} m/s^2 (use method 'ms-mbe')")
        if mean_members is not None and not (int(mean_members) == mean_members and 1 <= mean_members <= models.members):
            raise ValueError(f"mean_members: must be an integer in [1, {models.members}] or None, got {mean_members!r}")
        self.models = models
        self.env = env
        self.member = member
        self.mean_members = None if mean_members is None else int(mean_members)
        self._grid: dict[bytes, tuple[Any, NDArray]] = {}
        self._folded: dict[tuple, tuple[Any, Any, Any]] = {}  # (family, members, id(S)) -> (S, W, b)
        self._stacks: dict[tuple, tuple[Committee | None, list[int]]] = {}  # (families, members) -> hidden stack
        self._last_single: tuple[tuple, tuple[NDArray, NDArray, NDArray]] | None = None
        self.chunk_bytes = PAIR_CHUNK_BYTES
        self.workspace = Workspace()

    def clear_single_cache(self) -> None:
        """Forget the last single-body result, so the next call recomputes its plants.

        The interpolation matrices to the caller's frequency grid stay cached (they depend on the
        grid only).
        """
        self._last_single = None

    def with_mean_members(self, count: int | None) -> SurrogateTerms:
        """The same terms whose mean uses the first ``count`` committee members (None: all); spread unchanged."""
        out = SurrogateTerms(self.models, self.env, member=self.member, mean_members=count)
        out._grid, out._folded, out._stacks = self._grid, self._folded, self._stacks
        out.chunk_bytes = self.chunk_bytes
        return out

    # helpers
    def members(self) -> list[SurrogateTerms]:
        """One terms object per committee member (same models, no copies)."""
        out = []
        for k in range(self.models.members):
            t = SurrogateTerms(self.models, self.env, member=k)
            t._grid, t._folded, t._stacks = self._grid, self._folded, self._stacks
            t.chunk_bytes = self.chunk_bytes
            out.append(t)
        return out

    def _interp(self, omega: NDArray) -> tuple[Any, NDArray]:
        import torch

        w = np.asarray(omega, dtype=float)
        key = w.tobytes()
        hit = self._grid.get(key)
        if hit is None:
            src = self.models.omega
            tol = 1e-9 * src[-1]
            if w.ndim != 1 or w.size == 0 or w.min() < src[0] - tol or w.max() > src[-1] + tol:
                raise ValueError(f"omega must be a 1-D grid inside the surrogates' training range "
                                 f"[{src[0]:g}, {src[-1]:g}] rad/s; got [{w.min():g}, {w.max():g}]")
            S = torch.as_tensor(spline_matrix(src, np.clip(w, src[0], src[-1])).T, dtype=torch.float32)
            hit = (S, wavenumber(w, self.env.depth, self.env.g))
            if len(self._grid) > 16:
                self._grid.clear()
            self._grid[key] = hit
        return hit

    def _selection(self) -> tuple[int | slice | None, tuple]:
        """The members of the mean (None: all) and their cache key."""
        select: int | slice | None = self.member
        if select is None and self.mean_members is not None:
            select = slice(0, self.mean_members)
        return select, (("member", select) if isinstance(select, int) else ("first", self.mean_members))

    def _hidden(self, families: tuple[str, ...], x: Any) -> list[Any]:
        """Each family's last-layer inputs (k, N, H) of the mean for the same raw inputs ``x`` (N, n_in).

        One pass of the families' stacked hidden layers (:meth:`Committee.stacked_hidden`, cached)
        when they share the input box and shapes, else one pass per family.
        """
        select, selection = self._selection()
        committees = [self.models.committees[f] for f in families]
        key = (families, selection)
        if key not in self._stacks:
            sizes = [int(c._layers(select)[0][0].shape[0]) for c in committees]
            self._stacks[key] = (Committee.stacked_hidden(committees, select), sizes)
        stack, sizes = self._stacks[key]
        if stack is None:
            return [c.hidden(x, select) for c in committees]
        return list(stack.hidden(x).split(sizes, 0))

    def _predict(self, family: str, x: Any, S: Any, per_member: bool = False, out: Any = None,
                 hidden: Any = None) -> Any:
        """Targets on the caller's grid: (N, [2,] nw) float32, mean (or (K, N, ...) per member).

        ``out``: a (N, [2 *] nw) float32 tensor the mean is written into (no autograd); ``hidden``:
        the mean's last-layer inputs when known (:meth:`_hidden`).

        The mean folds the output scaling, the member average and the spline S into the last layer
        (:meth:`Committee.folded_mean`, cached per S): one GEMM from the members' hidden units to the
        caller's grid. On this CPU it measured faster than per-member outputs, mean and spline on both the
        80- and the 200-point grids (on the latter despite more flops: fewer passes over memory).
        """
        import torch

        committee = self.models.committees[family]
        n_src, nw = S.shape
        parts = (2,) if COMPLEX[family] else ()
        if per_member:
            y = committee(x, self.member)  # (K, N, n_out) float32
            return (y.reshape(-1, n_src) @ S).reshape(*y.shape[:-1], *parts, nw)
        select, selection = self._selection()
        key = (family, selection, id(S))
        hit = self._folded.get(key)
        if hit is None or hit[0] is not S:  # the entry holds S, so its id cannot be reused meanwhile
            if len(self._folded) > 96:
                self._folded.clear()
            hit = self._folded[key] = (S, *committee.folded_mean(S, select))
        _, W, b = hit
        h = committee.hidden(x, select) if hidden is None else hidden  # (k, N, H)
        return torch.addmm(b, h.transpose(0, 1).reshape(h.shape[1], -1), W, out=out).reshape(-1, *parts, nw)

    @staticmethod
    def _to_torch(*arrays: Any) -> tuple[bool, list[Any]]:
        import torch

        is_torch = any(isinstance(a, torch.Tensor) for a in arrays)
        return is_torch, [a if isinstance(a, torch.Tensor) else torch.as_tensor(np.asarray(a, dtype=float))
                          for a in arrays]

    # MBETerms protocol
    def single(self, radius: Any, draft: Any, omega: Any) -> tuple[Any, Any, Any]:
        """Isolated (A1 kg, B1 N s/m, F1 complex N/m phased at the centre), each (P, nw)."""
        return self._single(radius, draft, omega, per_member=False)

    def _single(self, radius: Any, draft: Any, omega: Any, per_member: bool) -> tuple[Any, Any, Any]:
        import torch

        is_torch, (R, D) = self._to_torch(radius, draft)
        R, D = torch.atleast_1d(R).double(), torch.atleast_1d(D).double()
        key = None
        if not is_torch:  # assemble, the provider and pair() all ask for the same plants: compute once
            key = (R.numpy().tobytes(), D.numpy().tobytes(), np.asarray(omega, float).tobytes(), per_member)
            if self._last_single is not None and self._last_single[0] == key:
                return self._last_single[1]
        S, _ = self._interp(omega)
        w = torch.as_tensor(np.asarray(omega, float)).float()
        ctx = torch.enable_grad() if is_torch else torch.no_grad()
        with ctx:
            x = family_inputs("single_a", R, D, xp=torch).float()
            R32 = R.float()
            sa = (self.env.rho * math.pi * R32**3)[:, None]
            sf = (self.env.rho * self.env.g * math.pi * R32**2)[:, None]
            hidden = [None] * len(SINGLE_FAMILIES) if per_member else self._hidden(SINGLE_FAMILIES, x)
            ta, tb, tf = (self._predict(f, x, S, per_member, hidden=h) for f, h in zip(SINGLE_FAMILIES, hidden))
            A1, B1, F1 = ta * sa, tb * w * sa, torch.complex(tf[..., 0, :], tf[..., 1, :]) * sf
        if is_torch:
            return A1.double(), B1.double(), F1.to(torch.complex128)
        out = (A1.numpy(), B1.numpy(), F1.numpy())
        self._last_single = (key, out)
        return out

    def pair(self, radius: Any, draft: Any, distance: Any, psi: Any, omega: Any) -> Any:
        """Pair terms (P, K, nw): totals A_pp^(pq), A_pq^(pq), B.., f_p^(pq) (phased at p)."""
        return self._pair(radius, draft, distance, psi, omega, per_member=False)

    def distance_boundary(self, family: str, radius: Any) -> Any:
        """Largest trained centre distance L_b = 2 R + max gap (m) of a pair family, per radius.

        Beyond it the pair terms follow the far-field law (:mod:`wecviz.hydro.farfield`).
        """
        max_gap = math.exp(float(self.models.committees[family].x_hi[2]))
        return 2.0 * radius + max_gap

    def chunk_rows(self, nw: int, per_member: bool = False, budget_bytes: int = PAIR_CHUNK_BYTES) -> int:
        """Pair rows (design x pair) per chunk so that one chunk's working memory stays within budget.

        Per row: every member's hidden activations and outputs (float32), then the spline to
        ``nw`` frequencies and about :data:`TRANSFORM_TEMPORARIES` (rows, nw) float32 temporaries of
        the transforms; with ``per_member`` all of these once per member.
        """
        c = self.models.committees["pair_exc"]
        K = 1 if self.member is not None else c.members
        widths = sum(int(W.shape[2]) for W in c.weights)
        per_row = 4 * (K * widths + (K if per_member else 1) * (2 + TRANSFORM_TEMPORARIES) * nw)
        return max(1, int(budget_bytes) // per_row)

    def _pair(self, radius: Any, draft: Any, distance: Any, psi: Any, omega: Any, per_member: bool) -> Any:
        import torch


        is_torch, (R, D, L, ps) = self._to_torch(radius, draft, distance, psi)
        R, D = torch.atleast_1d(R).double(), torch.atleast_1d(D).double()
        # row-major (design, pair): pair_geometry's fancy indexing gives pair-major memory, and mixed layouts
        # make every elementwise transform below a strided one
        L, ps = torch.atleast_2d(L).double().contiguous(), torch.atleast_2d(ps).double().contiguous()
        P, K = L.shape
        S, k_np = self._interp(omega)
        # float32 from the networks to the physical terms (phases kL <= 300 rad: 2e-5 rad error), float64 out
        w = torch.as_tensor(np.asarray(omega, float)).float()
        k = torch.as_tensor(k_np).float()
        ctx = torch.enable_grad() if is_torch else torch.no_grad()
        # numpy callers (the GA's populations): the temporaries live in the workspace of this shape,
        # unless another thread is using it (then this call allocates them)
        with ctx, self.workspace.claimed(not (is_torch or per_member)) as ws:
            A1, B1, F1 = self._single(R if is_torch else R.numpy(), D if is_torch else D.numpy(), omega,
                                      per_member)
            A1, B1, F1 = (torch.as_tensor(v) for v in (A1, B1, F1))
            # radiation terms depend on L only: evaluate each unordered pair once when the K columns
            # are the n (n - 1) ordered pairs of wecviz.hydro.mbe.pair_geometry (checked exactly)
            cols, back = _unordered_columns(L)
            R32 = R.float()
            Lu = L[:, cols]
            sa = (self.env.rho * math.pi * R32**3)[:, None, None]
            sf = (self.env.rho * self.env.g * math.pi * R32**2)[:, None, None]
            step = max(1, self.chunk_rows(w.numel(), per_member, self.chunk_bytes) // P)  # pair columns per chunk
            if ws is not None:
                ws.begin((P, K, w.numel()))
            families = ("pair_self", "pair_cross")
            bounds = {fam: self.distance_boundary(fam, R32)[:, None, None] for fam in families}
            if ws is None:
                parts = [self._radiation_chunk(R, D, Lu[:, c:c + step], S, k, w, sa, bounds, per_member)
                         for c in range(0, Lu.shape[1], step)]
                out = {fam: tuple(_joined([pt[fam][i] for pt in parts]) for i in (0, 1)) for fam in families}
            else:
                # the unordered pairs' terms: workspace when copied to the ordered pairs below, else returned
                shape = (P, Lu.shape[1], w.numel())
                out = {fam: tuple(ws.get(f"{fam}.{v}", shape, torch.float32) if back is not None
                                  else torch.empty(shape, dtype=torch.float32) for v in "AB") for fam in families}
                for c in range(0, Lu.shape[1], step):
                    self._radiation_chunk(R, D, Lu[:, c:c + step], S, k, w, sa, bounds, per_member, ws,
                                          {fam: (A[:, c:c + step], B[:, c:c + step]) for fam, (A, B) in out.items()})
            # totals of the self terms, then every unordered pair's terms copied to its two ordered pairs
            if ws is None:
                out["pair_self"] = (A1[..., None, :] + out["pair_self"][0], B1[..., None, :] + out["pair_self"][1])
            else:
                out["pair_self"] = (out["pair_self"][0].add_(A1[..., None, :]), out["pair_self"][1].add_(B1[..., None, :]))
            if back is not None:
                index = torch.as_tensor(back)
                out = {fam: tuple(v.index_select(-2, index) for v in vs) for fam, vs in out.items()}
            Lb = self.distance_boundary("pair_exc", R32)[:, None, None]
            if ws is None:
                f = _joined([self._excitation_chunk(R, D, L[:, c:c + step], ps[:, c:c + step], S, k, sf, Lb,
                                                    per_member) for c in range(0, K, step)])
            else:
                f = torch.empty((P, K, w.numel()), dtype=torch.complex64)
                for c in range(0, K, step):
                    self._excitation_chunk(R, D, L[:, c:c + step], ps[:, c:c + step], S, k, sf, Lb, per_member, ws,
                                           f[:, c:c + step])
            f += F1[..., None, :]  # in place: no second (P, K, nw) complex array
            (a_self, b_self), (a_cross, b_cross) = out["pair_self"], out["pair_cross"]
        vals = (a_self, a_cross, b_self, b_cross, f)
        if is_torch:
            vals = tuple(v.to(torch.complex128) if v.is_complex() else v.double() for v in vals)
        else:
            vals = tuple(v.numpy() for v in vals)
        return PairTerms(*vals)

    def _lead(self, per_member: bool) -> tuple[int, ...]:
        return (self.models.members,) if per_member and self.member is None else ((1,) if per_member else ())

    def _radiation_chunk(self, R: Any, D: Any, L: Any, S: Any, k: Any, w: Any, scale_a: Any, boundaries: dict[str, Any],
                         per_member: bool, workspace: Workspace | None = None,
                         results: dict[str, tuple[Any, Any]] | None = None) -> dict[str, tuple[Any, Any]]:
        """(A kg, B N s/m) of each radiation family (the keys of ``boundaries``) for the pair columns ``L`` (P, c), float32.

        The families share their inputs, and for the mean one stacked pass of their hidden layers
        (:meth:`_hidden`). With a ``workspace`` (numpy callers, mean only) the temporaries are its buffers
        and each family's (A, B) are written into the (P, c, nw) tensors (or views) ``results[family]``.
        """
        import torch

        P, c = L.shape
        families = tuple(boundaries)
        x = family_inputs(families[0], R[:, None].expand(P, c).reshape(-1), D[:, None].expand(P, c).reshape(-1),
                          L.reshape(-1), xp=torch).float()
        hidden = [None] * len(families) if per_member else self._hidden(families, x)
        nw = S.shape[1]
        shape = self._lead(per_member) + (P, c, -1)
        Lf = L.float()[..., None]
        buffers = dict.fromkeys(families)
        if workspace is not None:
            first = TransformBuffers.of(workspace, (P, c, nw), results[families[0]][1], results[families[0]][0])
            buffers = {f: first if i == 0 else replace(first, **{v: workspace.get(f"{f}.{v}", (P, c, nw), torch.float32)
                                                                 for v in ("amp", "c", "s")}, re=results[f][1],
                                                       im=results[f][0])
                       for i, f in enumerate(families)}
        multipliers = _shared_multipliers(k, Lf, boundaries, buffers)
        out = {}
        for family, h in zip(families, hidden):
            targets = None if workspace is None else workspace.get("targets", (P * c, 2 * nw), torch.float32)
            t = self._predict(family, x, S, per_member, targets, h)  # ([K,] P c, 2, nw)
            out[family] = radiation_from_targets(family, t[..., 0, :].reshape(shape), t[..., 1, :].reshape(shape), k,
                                                 Lf, w, scale_a, torch, boundaries[family], buffers[family],
                                                 multipliers[family])
        return out

    def _excitation_chunk(self, R: Any, D: Any, L: Any, psi: Any, S: Any, k: Any, scale_f: Any, boundary: Any,
                          per_member: bool, workspace: Workspace | None = None, result: Any = None) -> Any:
        """f_p^(pq) - F1 (complex64) for the pair columns ``L``, ``psi`` (P, c) (into ``result`` with a workspace)."""
        import torch

        P, c = L.shape
        x = family_inputs("pair_exc", R[:, None].expand(P, c).reshape(-1), D[:, None].expand(P, c).reshape(-1),
                          L.reshape(-1), psi.reshape(-1), xp=torch).float()
        nw = S.shape[1]
        targets = None if workspace is None else workspace.get("targets", (P * c, 2 * nw), torch.float32)
        t = self._predict("pair_exc", x, S, per_member, targets)
        shape = self._lead(per_member) + (P, c, -1)
        buffers = None if workspace is None else TransformBuffers.of(
            workspace, (P, c, nw), *(workspace.get(f"exc.{v}", (P, c, nw), torch.float32) for v in ("re", "im")))
        return excitation_from_targets(t[..., 0, :].reshape(shape), t[..., 1, :].reshape(shape), k,
                                       L.float()[..., None], torch.cos(psi).float()[..., None], scale_f, torch,
                                       boundary, buffers, result)

    def spread(self, radius: Any, draft: Any, omega: Any, distance: Any = None, psi: Any = None) -> dict[str, NDArray]:
        """Committee standard deviation (over the K members) of every term, numpy.

        Returns keys A1, B1, F1 (P, nw; |.| of the complex deviation for F1) and, when
        ``distance``/``psi`` are given, a_self, a_cross, b_self, b_cross, f_self (P, K, nw).
        """
        import torch

        def std(v: Any) -> NDArray:
            v = torch.as_tensor(v)
            d = v - v.mean(0, keepdim=True)
            return torch.sqrt((d.abs() ** 2).sum(0) / max(v.shape[0] - 1, 1)).numpy()

        R = np.atleast_1d(np.asarray(radius, float))
        D = np.atleast_1d(np.asarray(draft, float))
        A1, B1, F1 = self._single(R, D, omega, per_member=True)
        out = {"A1": std(A1), "B1": std(B1), "F1": std(F1)}
        if distance is not None:
            pt = self._pair(R, D, distance, psi, omega, per_member=True)
            out.update({n: std(getattr(pt, n)) for n in ("a_self", "a_cross", "b_self", "b_cross", "f_self")})
        return out


def load_default_terms(env: Environment = Environment(), directory: str | Path | None = None) -> SurrogateTerms:
    """The shipped SM-MBE terms (``data/models``; ``WECVIZ_MODELS`` overrides the directory)."""
    return SurrogateTerms(load_models(directory), env)


def load_student_terms(env: Environment = Environment(), directory: str | Path | None = None) -> SurrogateTerms | None:
    """SM-MBE terms of the distilled students (:func:`load_student`), or None when none are shipped."""
    student = load_student(directory)
    return None if student is None else SurrogateTerms(student, env)


__all__ = [
    "FAMILIES",
    "FORMAT",
    "Committee",
    "SurrogateLoadError",
    "SurrogateModels",
    "SurrogateTerms",
    "excitation_from_targets",
    "family_inputs",
    "load_default_terms",
    "load_models",
    "load_student",
    "load_student_terms",
    "pair_targets",
    "radiation_from_targets",
    "save_models",
    "save_student",
    "single_targets",
    "spline_matrix",
]
