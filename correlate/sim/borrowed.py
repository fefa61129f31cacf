"""Arrays that numba does not reference-count: the fields of the kernel structures and the step loop's buffers.

Every read of a structure field holding an array, and every array argument of a call numba cannot
prune, increments and later decrements the reference count of the array's memory owner: a call
and an atomic operation each (and, when threads share the arrays, a cache line bounced between
the cores).  In the kernel that cost more than the arithmetic.  :class:`BorrowedArray` is numba's
array type with a data model that has no reference-counted member, and :func:`borrowed` makes one
from an array inside compiled code.  Whoever holds the original array keeps the memory alive: the
Python handles of the structures (:mod:`correlate.sim.structs`), and ``integrate`` for its buffers
(:mod:`correlate.sim.integrator`).
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.core.datamodel import models, register_default
from numba.extending import intrinsic


class BorrowedArray(types.Array):
    """A numba array type without reference counting: an array borrowed from a structure.

    Its data model is numba's array model minus the memory owner's reference count: reading a
    structure field of this type, passing it to a function or letting it go out of scope counts
    nothing (numba emits no increment/decrement calls for it).  The structure's Python handle
    keeps the numpy arrays alive (``_arrays``).  Slices and views of it are ordinary arrays
    (with no owner, so their counts are a test of a null pointer).
    """

    def __init__(self, dtype, ndim, layout, readonly=False, aligned=True):
        name = f"borrowed_array({dtype}, {ndim}d, {layout})"
        super().__init__(dtype, ndim, layout, readonly=readonly, name=name, aligned=aligned)

    def copy(self, dtype=None, ndim=None, layout=None, readonly=None):
        return types.Array(
            self.dtype if dtype is None else dtype,
            self.ndim if ndim is None else ndim,
            self.layout if layout is None else layout,
            readonly=self.mutable is False if readonly is None else readonly,
            aligned=self.aligned,
        )


@register_default(BorrowedArray)
class BorrowedArrayModel(models.ArrayModel):
    """numba's array model with no reference-counted member."""

    def traverse(self, builder):
        return []

    def has_nrt_meminfo(self):
        return False


@intrinsic
def borrowed(typingctx, arr):
    """The array ``arr`` without its memory owner: numba counts no references to it.

    Every read of a structure field holding an array increments and later decrements the
    reference count of the array's memory owner, an atomic operation (and, when threads
    share the arrays, a cache line bounced between the cores).  The structures hold their
    arrays borrowed, so that these counts become a test of a null pointer; the Python handle
    of the structure keeps the numpy arrays alive instead (``_arrays``).
    """
    if not isinstance(arr, types.Array):
        return None
    out = BorrowedArray(arr.dtype, arr.ndim, arr.layout)

    def codegen(context, builder, sig, args):
        src = context.make_array(arr)(context, builder, value=args[0])
        dst = context.make_array(out)(context, builder)
        for name in ("parent", "nitems", "itemsize", "data", "shape", "strides"):
            setattr(dst, name, getattr(src, name))
        dst.meminfo = cgutils.get_null_value(src.meminfo.type)
        return dst._getvalue()

    return out(arr), codegen
