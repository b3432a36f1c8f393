"""Content fingerprints of values (:func:`fingerprint`) and the one memo keyed on them (:class:`ContentMemo`).

Two values with the same fingerprint are equal field by field, to the bit: dataclasses (by class and fields),
tuples, lists, dicts and mapping proxies (in order), NumPy arrays (dtype, shape and bytes), sparse matrices, and
scalars (by type and ``repr``, which round-trips floats exactly). A memo keyed on it (the trim of a sweep's cases)
therefore returns what the computation would; a value of any other kind raises TypeError, so that nothing is
memoised on a value this cannot see whole.
"""

from __future__ import annotations

import dataclasses
import hashlib
import types
from collections import OrderedDict

import numpy as np

_SCALARS = (type(None), bool, int, float, complex, str, bytes, np.generic)


def fingerprint(value) -> str:
    """A hex digest of ``value``'s content (module docstring); TypeError for a kind of value it does not know."""
    h = hashlib.blake2b(digest_size=20)
    _feed(h, value)
    return h.hexdigest()


class ContentMemo:
    """A process's memo of ``make()`` by the content of a value: at most ``size`` results, the least recently used
    dropped first. :meth:`get` returns the remembered result for a value of the same :func:`fingerprint`, else
    makes it (and does not remember it when the value cannot be fingerprinted). The results are shared: the
    caller treats them as read-only."""

    def __init__(self, size: int):
        self.size = size
        self._items: OrderedDict = OrderedDict()

    def get(self, value, make):
        try:
            key = fingerprint(value)
        except TypeError:
            return make()
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key]
        result = self._items[key] = make()
        while len(self._items) > self.size:
            self._items.popitem(last=False)
        return result

    def clear(self) -> None:
        self._items.clear()

    def __len__(self) -> int:
        return len(self._items)


def _feed(h, v) -> None:
    if isinstance(v, _SCALARS):
        h.update(f"{type(v).__name__}:{v!r};".encode())
    elif isinstance(v, np.ndarray):
        a = np.ascontiguousarray(v)
        h.update(f"nd:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes() if a.dtype != object else b"")
        if a.dtype == object:
            for x in a.ravel():
                _feed(h, x)
    elif dataclasses.is_dataclass(v) and not isinstance(v, type):
        h.update(f"dc:{type(v).__module__}.{type(v).__qualname__}(".encode())
        for f in dataclasses.fields(v):
            h.update(f"{f.name}=".encode())
            _feed(h, getattr(v, f.name))
        h.update(b")")
    elif isinstance(v, (tuple, list)):
        h.update(f"{type(v).__name__}[{len(v)}](".encode())
        for x in v:
            _feed(h, x)
        h.update(b")")
    elif isinstance(v, (dict, types.MappingProxyType)):
        h.update(f"map[{len(v)}](".encode())
        for k, x in v.items():
            _feed(h, k)
            _feed(h, x)
        h.update(b")")
    elif hasattr(v, "tocoo") and hasattr(v, "shape"):  # a scipy.sparse matrix or array
        c = v.tocoo()
        h.update(f"sparse:{type(v).__name__}:{c.shape};".encode())
        for a in (c.row, c.col, c.data):
            _feed(h, np.asarray(a))
    else:
        raise TypeError(f"no fingerprint of a {type(v).__module__}.{type(v).__qualname__}")
