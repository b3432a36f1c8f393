"""Aerofoil polar files: a section's cl, cd and cm on a grid of angle of attack, Reynolds number and flap
deflection (docs/model-format.md#polar-files), read into :class:`flexflight.model.Polar` and written back.

A polar file is TOML::

    title = "NACA 0012"                  # optional
    source = "how it was made"           # optional
    alpha_deg = [-180.0, ..., 180.0]     # strictly increasing, at least 2
    reynolds = [1e5, 1e6]                # optional: strictly increasing, positive
    flap_deg = [-10.0, 0.0, 10.0]        # optional: strictly increasing
    cl = [...]                           # [flap][reynolds][alpha], the axes not given left out
    cd = [...]
    cm = [...]                           # about the surface's aerodynamic centre, nose up

Every problem is one :class:`~flexflight.errors.InputError` naming the file and the key.
"""

from __future__ import annotations

import math

import numpy as np

from flexflight.model import Polar
from flexflight.tables import Checks, is_number, read_toml

_KEYS = ("title", "source", "alpha_deg", "reynolds", "flap_deg", "cl", "cd", "cm")


def read_polar(path) -> Polar:
    """The polar file at ``path`` (see the module's docstring)."""
    return polar_from_dict(read_toml(path), str(path))


def polar_from_dict(doc: dict, source: str) -> Polar:
    """A :class:`Polar` from a parsed polar document; ``source`` names it in messages."""
    c = Checks(source)
    c.check_keys(doc, "", _KEYS)
    for k in ("title", "source"):
        if k in doc and not isinstance(doc[k], str):
            c.fail(k, "a string", doc[k], has_got=True)
    alpha = _axis(c, doc, "alpha_deg", "angles of attack in degrees, strictly increasing, at least 2",
                  required=True, minimum=2)
    reynolds = _axis(c, doc, "reynolds", "Reynolds numbers, positive and strictly increasing", minimum=1)
    if len(reynolds) and reynolds[0] <= 0:
        c.fail("reynolds", "Reynolds numbers, positive and strictly increasing", doc["reynolds"], has_got=True)
    flap = _axis(c, doc, "flap_deg", "flap deflections in degrees, strictly increasing", minimum=1)
    dims = [n for n in (len(flap), len(reynolds)) if n] + [len(alpha)]
    shape = (max(len(flap), 1), max(len(reynolds), 1), len(alpha))
    values = {}
    for k in ("cl", "cd", "cm"):
        expected = ("a nested list of finite numbers, [" + "][".join(
            n for n, m in (("flap_deg", len(flap)), ("reynolds", len(reynolds))) if m) + ("][" if len(dims) > 1 else "")
            + f"alpha_deg]: shape {tuple(dims)}")
        if k not in doc:
            c.fail(k, f"{expected} (required key is missing)")
        arr = _nested(doc[k], dims)
        if arr is None:
            c.fail(k, expected, _shape_text(doc[k]), has_got=True)
        values[k] = arr.reshape(shape)
    return Polar(alpha=np.radians(alpha), reynolds=reynolds, flap=np.radians(flap), source=source, **values)


def _axis(c: Checks, doc, key, expected, *, required=False, minimum=1) -> np.ndarray:
    if key not in doc:
        if required:
            c.fail(key, f"{expected} (required key is missing)")
        return np.zeros(0)
    v = doc[key]
    if not (isinstance(v, list) and len(v) >= minimum and all(is_number(x) and math.isfinite(x) for x in v)):
        c.fail(key, expected, v, has_got=True)
    a = np.array(v, float)
    if np.any(np.diff(a) <= 0):
        c.fail(key, expected, v, has_got=True)
    return a


def _nested(v, dims):
    """``v`` as an array of shape ``dims`` if it is a nested list of finite numbers of exactly that shape."""
    if len(dims) == 1:
        if isinstance(v, list) and len(v) == dims[0] and all(is_number(x) and math.isfinite(x) for x in v):
            return np.array(v, float)
        return None
    if not (isinstance(v, list) and len(v) == dims[0]):
        return None
    parts = [_nested(x, dims[1:]) for x in v]
    return None if any(p is None for p in parts) else np.stack(parts)


def _shape_text(v) -> str:
    dims = []
    while isinstance(v, list):
        dims.append(len(v))
        v = v[0] if v else None
    return f"a value of shape {tuple(dims)}" if dims else repr(v)


def write_polar(polar: Polar, path, *, title: str = "", source: str = "") -> None:
    """Write ``polar`` as a polar file at ``path`` (the axes of one value left out)."""

    def arr(a):
        a = np.asarray(a)
        if a.ndim == 1:
            return "[" + ", ".join(f"{x:.10g}" for x in a) + "]"
        return "[\n" + ",\n".join("  " + arr(x) for x in a) + ",\n]"

    def squeeze(a):
        a = np.asarray(a)
        if not len(polar.flap):
            a = a[0]
        if not len(polar.reynolds):
            a = a[0] if a.ndim == 2 else a[:, 0]
        return a

    lines = []
    if title:
        lines.append(f"title = {_toml_string(title)}")
    if source:
        lines.append(f"source = {_toml_string(source)}")
    lines.append(f"alpha_deg = {arr(np.degrees(polar.alpha))}")
    if len(polar.reynolds):
        lines.append(f"reynolds = {arr(polar.reynolds)}")
    if len(polar.flap):
        lines.append(f"flap_deg = {arr(np.degrees(polar.flap))}")
    for k in ("cl", "cd", "cm"):
        lines.append(f"{k} = {arr(squeeze(getattr(polar, k)))}")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines) + "\n")


def _toml_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
