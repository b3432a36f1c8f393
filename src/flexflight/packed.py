"""The compiled kernels' packed arguments: :class:`Packed`."""

from __future__ import annotations

from numba import njit, types
from numba.experimental import structref


@structref.register
class _PackedType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class Packed(structref.StructRefProxy):
    """A tuple of a compiled kernel's constant arguments, held by numba: ``Packed(args)``; a kernel reads the
    tuple as ``.args`` (its arrays are the ones given, not copies). It is passed and unboxed as one argument:
    numba unboxes every argument (every member of a tuple) at every call, about 0.1 µs an array (25 µs for the
    iterations' 200 arguments before)."""

    @property
    def args(self):
        return _packed_args(self)


structref.define_proxy(Packed, _PackedType, ["args"])


@njit(cache=True)
def _packed_args(packed):
    return packed.args
