"""The compiled kernels' packed arguments: :class:`Packed`."""

from __future__ import annotations

from numba import njit, types
from numba.experimental import structref
from numba.extending import overload


@structref.register
class _PackedType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class Packed(structref.StructRefProxy):
    """A tuple of a compiled kernel's constant arguments, held by numba: ``Packed(args)``; a kernel reads the
    tuple as ``.args`` (its arrays are the ones given, not copies). It is passed and unboxed as one argument:
    numba unboxes every argument (every member of a tuple) at every call, about 0.1 µs an array (25 µs for the
    iterations' 200 arguments before)."""

    def __new__(cls, args):
        # (built by a cached compiled function: structref's own constructor compiles anew in every process, 0.2 to
        # 0.5 s a tuple type)
        return _new_packed(tuple(args))

    @property
    def args(self):
        return _packed_args(self)


structref.define_proxy(Packed, _PackedType, ["args"])


def _make_packed(args):
    """:func:`_new_packed`'s body (typed at compile time by its overload)."""


@overload(_make_packed)
def _make_packed_overload(args):
    packed_type = _PackedType([("args", args)])

    def impl(args):
        packed = structref.new(packed_type)
        packed.args = args
        return packed

    return impl


@njit(cache=True)
def _new_packed(args):
    return _make_packed(args)


@njit(cache=True)
def _packed_args(packed):
    return packed.args
