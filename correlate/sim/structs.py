"""Numba structure types of the kernel data ``K`` and the workspace ``S``, from one field spec each.

Structrefs (passed by reference) instead of namedtuples: numba compiles a
function taking a 60-field namedtuple in seconds, one taking a structref in
a tenth of that, and both are cached on disk.

:data:`KD_SPEC` and :data:`WS_SPEC` are the only field lists.  Everything else
is generated from them: the field-name tuples :data:`KD_FIELDS` and
:data:`WS_FIELDS`, the Python namedtuples :class:`KernelData` and
:class:`Workspace` (used by :mod:`correlate.sim.assemble` and the pure-Python
reference), the numba structure types and their jitted constructors
:func:`make_kernel_data` and :func:`make_workspace` (source generated from the
spec, written next to the generated kernels and compiled with ``cache=True``),
and the arrays of a fresh workspace (:func:`workspace_arrays`, from each
field's shape and fill value).
"""

from __future__ import annotations

import inspect
import sys
from collections import namedtuple

import numpy as np
from numba import types
from numba.core import cgutils
from numba.core.datamodel import models, register_default
from numba.experimental import structref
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


F1 = BorrowedArray(types.float64, 1, "C")
F2 = BorrowedArray(types.float64, 2, "C")
F3 = BorrowedArray(types.float64, 3, "C")
I1 = BorrowedArray(types.int64, 1, "C")


@structref.register
class KernelDataType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


@structref.register
class WorkspaceType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class KernelDataRef(structref.StructRefProxy):
    """Python handle of a kernel-data structure (opaque; ``_arrays`` keeps its arrays alive)."""


class WorkspaceRef(structref.StructRefProxy):
    """Python handle of a workspace structure (opaque; ``_arrays`` keeps its arrays alive)."""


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


structref.define_boxing(KernelDataType, KernelDataRef)
structref.define_boxing(WorkspaceType, WorkspaceRef)

#: Kernel data: (field, numba type, meaning).  Read only in the kernel; index 0 of the bodies is the
#: fixed world frame.
KD_SPEC = (
    # bodies
    ("b_mass", F1, "mass [kg]"),
    ("b_inertia", F2, "principal moments of inertia, body frame [kg m^2]"),
    ("b_mode", I1, "0 free, 1 fixed, 2 on one axis"),
    ("b_axis", F2, "world direction of an axis-constrained body"),
    # markers and lobes
    ("mk_body", I1, "body of each marker"),
    ("mk_local", F2, "marker position, body frame [m]"),
    ("lb_body", I1, "body of each lobe"),
    ("lb_local", F2, "lobe centre, body frame [m]"),
    ("lb_R", F1, "lobe radius [m]"),
    ("lb_chamber", I1, "chamber of each lobe"),
    # surfaces and lobe-surface contact candidates
    ("sf_kind", I1, "0 plane, 1 rigid sphere"),
    ("sf_body", I1, "body of each surface"),
    ("sf_point", F2, "plane point or sphere centre, body frame [m]"),
    ("sf_normal", F2, "plane normal, body frame"),
    ("sf_R", F1, "sphere radius [m]"),
    ("sf_mu", F1, "Coulomb friction coefficient"),
    ("sf_wrap_h", F1, "penetration beyond which the wrapped skin carries the load [m]"),
    ("sf_wrap_k", F1, "stiffness of the wrapped skin [N/m]"),
    ("cs_lobe", I1, "lobe of each lobe-surface contact"),
    ("cs_surf", I1, "surface of each lobe-surface contact"),
    ("cs_event", I1, "1 where the contact counts for the impact events"),
    # lobe-lobe pairs of different bags
    ("cl_i", I1, "first lobe of each pair"),
    ("cl_j", I1, "second lobe of each pair"),
    # chambers
    ("ch_V0", F1, "nominal volume [m^3] (0 for a deploying bag)"),
    ("ch_wall_area", F1, "wall area [m^2]"),
    ("ch_pref", F1, "reference pressure of the compliance law [Pa]"),
    ("ch_compliance", F1, "membrane compliance scale [m^3/Pa]"),
    ("ch_sigma", F1, "fabric areal density [kg/m^2]"),
    ("ch_length", F1, "length of the chamber [m]"),
    # deploying bags
    ("dp_chamber", I1, "chamber"),
    ("dp_base", I1, "base body"),
    ("dp_front", I1, "front body"),
    ("dp_axis", F2, "deployment direction (world)"),
    ("dp_depth", F1, "design depth [m]"),
    ("dp_Vdesign", F1, "design volume [m^3]"),
    ("dp_Vfold", F1, "folded volume [m^3]"),
    ("dp_damping", F1, "mass-weighted damping [1/s]"),
    ("dp_tether", F1, "tether stiffness [N/m]"),
    ("dp_shape", I1, "volume law: 0 prism, 1 dome"),
    # tendons
    ("td_m1", I1, "start marker"),
    ("td_m2", I1, "end marker"),
    ("td_k", F1, "stiffness [N/m]"),
    ("td_T0", F1, "initial tension [N]"),
    ("td_l0", F1, "initial length [m]"),
    ("td_c", F1, "damping [N s/m]"),
    ("td_meff", F1, "effective mass for damping ratios [kg]"),
    # orifices, vents, inflators
    ("or_a", I1, "first chamber"),
    ("or_b", I1, "second chamber"),
    ("or_cda", F1, "discharge coefficient x area [m^2]"),
    ("vt_chamber", I1, "chamber"),
    ("vt_cda", F1, "discharge coefficient x area [m^2]"),
    ("vt_popen", F1, "opening pressure [Pa] (0: by time)"),
    ("vt_topen0", F1, "opening time [s] (inf: by pressure, -inf: always open)"),
    ("vt_ramp", F1, "opening time of the ramp [s]"),
    ("if_chamber", I1, "chamber"),
    ("if_off", I1, "offset of the table in if_t, if_mdot, if_T"),
    ("if_n", I1, "table length"),
    ("if_t", F1, "table times [s]"),
    ("if_mdot", F1, "table mass flows [kg/s]"),
    ("if_T", F1, "table gas temperatures [K]"),
    # global
    ("gas", F1, "[cp, cv, R, gamma]"),
    ("amb", F1, "[p [Pa], T [K], rho [kg/m^3]] of the ambient"),
    ("grav", F1, "gravity [m/s^2]"),
    # effects (library order)
    ("eff_active", I1, "1 where the model has the effect"),
    ("eff_poff", I1, "offset of the effect's parameters in P"),
    ("eff_soff", I1, "offset of the effect's states in y"),
    # rock fields: per surface the downhill direction and its block of rocks (world centres, radii,
    # sorted by the downhill coordinate rk_u), the largest radius and top height; per (lobe, rock
    # surface) a block of rb_M contact slots starting at cs index rb_cs0
    ("sf_dir", F2, "downhill direction of a plane (world)"),
    ("rk_c", F2, "rock centres (world) [m]"),
    ("rk_R", F1, "rock radii [m]"),
    ("rk_u", F1, "downhill coordinate of each rock [m] (sorted per surface)"),
    ("sf_rk_off", I1, "first rock of each surface"),
    ("sf_rk_n", I1, "number of rocks of each surface"),
    ("sf_rk_Rmax", F1, "largest rock radius of each surface [m]"),
    ("sf_rk_top", F1, "highest rock top of each surface [m]"),
    ("rb_lobe", I1, "lobe of each rock-contact block"),
    ("rb_surf", I1, "surface of each rock-contact block"),
    ("rb_cs0", I1, "first contact slot of each block"),
    ("rb_M", I1, "slots of each block"),
)

#: Workspace: (field, numba type, shape in counts of the kernel data, fill).  The counts are named in
#: :func:`_counts`; a fill given as a string copies that kernel-data field.
WS_SPEC = (
    # bodies: rotation matrix, position, velocity, world angular velocity, force, torque, acceleration
    ("R", F3, ("nb", 3, 3), 0.0),
    ("xb", F2, ("nb", 3), 0.0),
    ("vb", F2, ("nb", 3), 0.0),
    ("wb", F2, ("nb", 3), 0.0),
    ("F", F2, ("nb", 3), 0.0),
    ("Tq", F2, ("nb", 3), 0.0),
    ("acc", F2, ("nb", 3), 0.0),
    # markers, lobes, surfaces: world position, velocity (surface normal, reaction force)
    ("mk_x", F2, ("nm", 3), 0.0),
    ("mk_v", F2, ("nm", 3), 0.0),
    ("lb_x", F2, ("nl", 3), 0.0),
    ("lb_v", F2, ("nl", 3), 0.0),
    ("sf_x", F2, ("ns", 3), 0.0),
    ("sf_v", F2, ("ns", 3), 0.0),
    ("sf_n", F2, ("ns", 3), 0.0),
    ("sf_F", F2, ("ns", 3), 0.0),
    # chambers
    ("p", F1, ("nc",), 0.0),
    ("T", F1, ("nc",), 0.0),
    ("m", F1, ("nc",), 0.0),
    ("U", F1, ("nc",), 0.0),
    ("V", F1, ("nc",), 0.0),
    ("Vg", F1, ("nc",), 0.0),
    ("dVg", F1, ("nc",), 0.0),
    ("C", F1, ("nc",), 0.0),
    ("rho", F1, ("nc",), 0.0),
    ("mdot", F1, ("nc",), 0.0),
    ("edot", F1, ("nc",), 0.0),
    ("pf", F1, ("nc",), 0.0),
    ("dp", F1, ("nc",), 0.0),
    # lobe-surface contacts
    ("cs_h", F1, ("ncs",), 0.0),
    ("cs_hdot", F1, ("ncs",), 0.0),
    ("cs_A", F1, ("ncs",), 0.0),
    ("cs_Adot", F1, ("ncs",), 0.0),
    ("cs_dVdh", F1, ("ncs",), 0.0),
    ("cs_n", F2, ("ncs", 3), 0.0),
    ("cs_pt", F2, ("ncs", 3), 0.0),
    ("cs_vt", F2, ("ncs", 3), 0.0),
    ("cs_Fn", F1, ("ncs",), 0.0),
    # lobe-lobe contacts
    ("cl_a2", F1, ("ncl",), 0.0),
    ("cl_d", F1, ("ncl",), 0.0),
    ("cl_ddot", F1, ("ncl",), 0.0),
    ("cl_u", F2, ("ncl", 3), 0.0),
    ("cl_pt", F2, ("ncl", 3), 0.0),
    ("cl_dx1", F1, ("ncl",), 0.0),
    ("cl_Fn", F1, ("ncl",), 0.0),
    # tendons
    ("td_l", F1, ("nt",), 0.0),
    ("td_ldot", F1, ("nt",), 0.0),
    ("td_u", F2, ("nt", 3), 0.0),
    ("td_kf", F1, ("nt",), 1.0),
    ("td_c", F1, ("nt",), 0.0),
    ("td_T", F1, ("nt",), 0.0),
    # orifices, vents, inflators
    ("or_cdf", F1, ("no",), 1.0),
    ("or_mdot", F1, ("no",), 0.0),
    ("vt_cdf", F1, ("nv",), 1.0),
    ("vt_mdot", F1, ("nv",), 0.0),
    ("vt_topen", F1, ("nv",), "vt_topen0"),
    ("if_mdot", F1, ("ni",), 0.0),
    # deploying bags
    ("dp_s", F1, ("nd",), 0.0),
    ("dp_sdot", F1, ("nd",), 0.0),
    ("dp_dVds", F1, ("nd",), 0.0),
    # event gap [m], status flag (1 collapsed volume, 2 too many rock contacts), rock contacts per block
    ("gap", F1, ("one",), 0.0),
    ("flag", I1, ("one",), 0),
    ("rb_n", I1, ("nrb",), 0),
    ("cs_rock", I1, ("ncs",), -1),
)

KD_FIELDS = tuple(f[0] for f in KD_SPEC)
WS_FIELDS = tuple(f[0] for f in WS_SPEC)
KernelData = namedtuple("KernelData", KD_FIELDS)
Workspace = namedtuple("Workspace", WS_FIELDS)
kernel_data_type = KernelDataType([(f[0], f[1]) for f in KD_SPEC])
workspace_type = WorkspaceType([(f[0], f[1]) for f in WS_SPEC])


def _counts(K) -> dict[str, int]:
    """Sizes of the workspace arrays, from the kernel data."""
    return {
        "nb": K.b_mass.shape[0],
        "nm": K.mk_body.shape[0],
        "nl": K.lb_body.shape[0],
        "ns": K.sf_body.shape[0],
        "nc": K.ch_V0.shape[0],
        "ncs": K.cs_lobe.shape[0],
        "ncl": K.cl_i.shape[0],
        "nt": K.td_k.shape[0],
        "no": K.or_a.shape[0],
        "nv": K.vt_chamber.shape[0],
        "ni": K.if_chamber.shape[0],
        "nd": K.dp_chamber.shape[0],
        "nrb": K.rb_lobe.shape[0],
        "one": 1,
    }


def workspace_arrays(K: KernelData) -> Workspace:
    """The numpy arrays of a fresh workspace for kernel data ``K``."""
    counts = _counts(K)
    arrays = []
    for name, typ, shape, fill in WS_SPEC:
        dims = tuple(counts[d] if isinstance(d, str) else d for d in shape)
        if isinstance(fill, str):
            a = np.array(getattr(K, fill), dtype=np.float64)
        else:
            dtype = np.int64 if typ.dtype == types.int64 else np.float64
            a = np.full(dims, fill, dtype=dtype)
        if a.shape != dims:
            raise AssertionError(f"workspace field {name}: shape {a.shape}, spec {dims}")
        arrays.append(a)
    return Workspace(*arrays)


def constructor_source() -> str:
    """Source of the jitted constructors of both structures (generated from the specs)."""

    def one(fn_name, type_name, fields):
        lines = ["@njit(cache=True)", f"def {fn_name}({', '.join(fields)}):", f"    st = structref.new({type_name})"]
        lines += [f"    st.{f} = borrowed({f})" for f in fields]
        lines += ["    return st", "", ""]
        return lines

    src = [
        "# Generated by correlate.sim.structs from KD_SPEC and WS_SPEC: the structure constructors.",
        "from numba import njit",
        "from numba.experimental import structref",
        "from correlate.sim.structs import borrowed, kernel_data_type, workspace_type",
        "",
        "",
        *one("make_kernel_data", "kernel_data_type", KD_FIELDS),
        *one("make_workspace", "workspace_type", WS_FIELDS),
    ]
    return "\n".join(src).rstrip() + "\n"


_CONSTRUCTORS = None


def _constructors():
    global _CONSTRUCTORS
    if _CONSTRUCTORS is None:
        from .codegen import load_generated

        # the structure types are part of the compiled constructors: this module's text is a dependency
        _CONSTRUCTORS = load_generated(
            constructor_source(), "structs", depends=(inspect.getsource(sys.modules[__name__]),)
        )
    return _CONSTRUCTORS


def make_kernel_data(*arrays):
    """The numba structure of kernel data given as its fields in :data:`KD_FIELDS` order.

    The structure borrows the arrays (:func:`borrowed`); its handle keeps them alive.
    """
    st = _constructors().make_kernel_data(*arrays)
    st._arrays = arrays
    return st


def make_workspace(*arrays):
    """The numba structure of a workspace given as its fields in :data:`WS_FIELDS` order.

    The structure borrows the arrays (:func:`borrowed`); its handle keeps them alive.
    """
    st = _constructors().make_workspace(*arrays)
    st._arrays = arrays
    return st
