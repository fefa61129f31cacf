"""Numba structure types of the kernel data ``K`` and the workspace ``S``.

Structrefs (passed by reference) instead of namedtuples: numba compiles a
function taking a 60-field namedtuple in seconds, one taking a structref in
a tenth of that, and both are cached on disk.  ``make_kernel_data`` and
``make_workspace`` build them from the Python namedtuples of
:mod:`correlate.sim.assemble`; the field lists here and there must match
(checked on import).

Generated field by field (do not reorder without updating assemble.py).
"""

from numba import njit, types
from numba.experimental import structref


@structref.register
class KernelDataType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


@structref.register
class WorkspaceType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class KernelDataRef(structref.StructRefProxy):
    """Python handle of a kernel-data structure (opaque)."""


class WorkspaceRef(structref.StructRefProxy):
    """Python handle of a workspace structure (opaque)."""


structref.define_boxing(KernelDataType, KernelDataRef)
structref.define_boxing(WorkspaceType, WorkspaceRef)
KD_SPEC = (
    ("b_mass", types.float64[::1]),
    ("b_inertia", types.float64[:, ::1]),
    ("b_mode", types.int64[::1]),
    ("b_axis", types.float64[:, ::1]),
    ("mk_body", types.int64[::1]),
    ("mk_local", types.float64[:, ::1]),
    ("lb_body", types.int64[::1]),
    ("lb_local", types.float64[:, ::1]),
    ("lb_R", types.float64[::1]),
    ("lb_chamber", types.int64[::1]),
    ("sf_kind", types.int64[::1]),
    ("sf_body", types.int64[::1]),
    ("sf_point", types.float64[:, ::1]),
    ("sf_normal", types.float64[:, ::1]),
    ("sf_R", types.float64[::1]),
    ("sf_mu", types.float64[::1]),
    ("sf_wrap_h", types.float64[::1]),
    ("sf_wrap_k", types.float64[::1]),
    ("cs_lobe", types.int64[::1]),
    ("cs_surf", types.int64[::1]),
    ("cs_event", types.int64[::1]),
    ("cl_i", types.int64[::1]),
    ("cl_j", types.int64[::1]),
    ("ch_V0", types.float64[::1]),
    ("ch_wall_area", types.float64[::1]),
    ("ch_pref", types.float64[::1]),
    ("ch_compliance", types.float64[::1]),
    ("ch_sigma", types.float64[::1]),
    ("ch_length", types.float64[::1]),
    ("dp_chamber", types.int64[::1]),
    ("dp_base", types.int64[::1]),
    ("dp_front", types.int64[::1]),
    ("dp_axis", types.float64[:, ::1]),
    ("dp_depth", types.float64[::1]),
    ("dp_Vdesign", types.float64[::1]),
    ("dp_Vfold", types.float64[::1]),
    ("dp_damping", types.float64[::1]),
    ("dp_tether", types.float64[::1]),
    ("td_m1", types.int64[::1]),
    ("td_m2", types.int64[::1]),
    ("td_k", types.float64[::1]),
    ("td_T0", types.float64[::1]),
    ("td_l0", types.float64[::1]),
    ("td_c", types.float64[::1]),
    ("td_meff", types.float64[::1]),
    ("or_a", types.int64[::1]),
    ("or_b", types.int64[::1]),
    ("or_cda", types.float64[::1]),
    ("vt_chamber", types.int64[::1]),
    ("vt_cda", types.float64[::1]),
    ("vt_popen", types.float64[::1]),
    ("vt_topen0", types.float64[::1]),
    ("vt_ramp", types.float64[::1]),
    ("if_chamber", types.int64[::1]),
    ("if_off", types.int64[::1]),
    ("if_n", types.int64[::1]),
    ("if_t", types.float64[::1]),
    ("if_mdot", types.float64[::1]),
    ("if_T", types.float64[::1]),
    ("gas", types.float64[::1]),
    ("amb", types.float64[::1]),
    ("grav", types.float64[::1]),
    ("eff_active", types.int64[::1]),
    ("eff_poff", types.int64[::1]),
    ("eff_soff", types.int64[::1]),
    ("sf_dir", types.float64[:, ::1]),
    ("rk_c", types.float64[:, ::1]),
    ("rk_R", types.float64[::1]),
    ("rk_u", types.float64[::1]),
    ("sf_rk_off", types.int64[::1]),
    ("sf_rk_n", types.int64[::1]),
    ("sf_rk_Rmax", types.float64[::1]),
    ("sf_rk_top", types.float64[::1]),
    ("rb_lobe", types.int64[::1]),
    ("rb_surf", types.int64[::1]),
    ("rb_cs0", types.int64[::1]),
    ("rb_M", types.int64[::1]),
)
WS_SPEC = (
    ("R", types.float64[:, :, ::1]),
    ("xb", types.float64[:, ::1]),
    ("vb", types.float64[:, ::1]),
    ("wb", types.float64[:, ::1]),
    ("F", types.float64[:, ::1]),
    ("Tq", types.float64[:, ::1]),
    ("acc", types.float64[:, ::1]),
    ("mk_x", types.float64[:, ::1]),
    ("mk_v", types.float64[:, ::1]),
    ("lb_x", types.float64[:, ::1]),
    ("lb_v", types.float64[:, ::1]),
    ("sf_x", types.float64[:, ::1]),
    ("sf_v", types.float64[:, ::1]),
    ("sf_n", types.float64[:, ::1]),
    ("sf_F", types.float64[:, ::1]),
    ("p", types.float64[::1]),
    ("T", types.float64[::1]),
    ("m", types.float64[::1]),
    ("U", types.float64[::1]),
    ("V", types.float64[::1]),
    ("Vg", types.float64[::1]),
    ("dVg", types.float64[::1]),
    ("C", types.float64[::1]),
    ("rho", types.float64[::1]),
    ("mdot", types.float64[::1]),
    ("edot", types.float64[::1]),
    ("pf", types.float64[::1]),
    ("dp", types.float64[::1]),
    ("cs_h", types.float64[::1]),
    ("cs_hdot", types.float64[::1]),
    ("cs_A", types.float64[::1]),
    ("cs_Adot", types.float64[::1]),
    ("cs_dVdh", types.float64[::1]),
    ("cs_n", types.float64[:, ::1]),
    ("cs_pt", types.float64[:, ::1]),
    ("cs_vt", types.float64[:, ::1]),
    ("cs_Fn", types.float64[::1]),
    ("cl_a2", types.float64[::1]),
    ("cl_d", types.float64[::1]),
    ("cl_ddot", types.float64[::1]),
    ("cl_u", types.float64[:, ::1]),
    ("cl_pt", types.float64[:, ::1]),
    ("cl_dx1", types.float64[::1]),
    ("cl_Fn", types.float64[::1]),
    ("td_l", types.float64[::1]),
    ("td_ldot", types.float64[::1]),
    ("td_u", types.float64[:, ::1]),
    ("td_kf", types.float64[::1]),
    ("td_c", types.float64[::1]),
    ("td_T", types.float64[::1]),
    ("or_cdf", types.float64[::1]),
    ("or_mdot", types.float64[::1]),
    ("vt_cdf", types.float64[::1]),
    ("vt_mdot", types.float64[::1]),
    ("vt_topen", types.float64[::1]),
    ("if_mdot", types.float64[::1]),
    ("dp_s", types.float64[::1]),
    ("dp_sdot", types.float64[::1]),
    ("dp_dVds", types.float64[::1]),
    ("gap", types.float64[::1]),
    ("flag", types.int64[::1]),
    ("rb_n", types.int64[::1]),
    ("cs_rock", types.int64[::1]),
)
kernel_data_type = KernelDataType(list(KD_SPEC))
workspace_type = WorkspaceType(list(WS_SPEC))


@njit(cache=True)
def make_kernel_data(
    b_mass,
    b_inertia,
    b_mode,
    b_axis,
    mk_body,
    mk_local,
    lb_body,
    lb_local,
    lb_R,
    lb_chamber,
    sf_kind,
    sf_body,
    sf_point,
    sf_normal,
    sf_R,
    sf_mu,
    sf_wrap_h,
    sf_wrap_k,
    cs_lobe,
    cs_surf,
    cs_event,
    cl_i,
    cl_j,
    ch_V0,
    ch_wall_area,
    ch_pref,
    ch_compliance,
    ch_sigma,
    ch_length,
    dp_chamber,
    dp_base,
    dp_front,
    dp_axis,
    dp_depth,
    dp_Vdesign,
    dp_Vfold,
    dp_damping,
    dp_tether,
    td_m1,
    td_m2,
    td_k,
    td_T0,
    td_l0,
    td_c,
    td_meff,
    or_a,
    or_b,
    or_cda,
    vt_chamber,
    vt_cda,
    vt_popen,
    vt_topen0,
    vt_ramp,
    if_chamber,
    if_off,
    if_n,
    if_t,
    if_mdot,
    if_T,
    gas,
    amb,
    grav,
    eff_active,
    eff_poff,
    eff_soff,
    sf_dir,
    rk_c,
    rk_R,
    rk_u,
    sf_rk_off,
    sf_rk_n,
    sf_rk_Rmax,
    sf_rk_top,
    rb_lobe,
    rb_surf,
    rb_cs0,
    rb_M,
):
    st = structref.new(kernel_data_type)
    st.b_mass = b_mass
    st.b_inertia = b_inertia
    st.b_mode = b_mode
    st.b_axis = b_axis
    st.mk_body = mk_body
    st.mk_local = mk_local
    st.lb_body = lb_body
    st.lb_local = lb_local
    st.lb_R = lb_R
    st.lb_chamber = lb_chamber
    st.sf_kind = sf_kind
    st.sf_body = sf_body
    st.sf_point = sf_point
    st.sf_normal = sf_normal
    st.sf_R = sf_R
    st.sf_mu = sf_mu
    st.sf_wrap_h = sf_wrap_h
    st.sf_wrap_k = sf_wrap_k
    st.cs_lobe = cs_lobe
    st.cs_surf = cs_surf
    st.cs_event = cs_event
    st.cl_i = cl_i
    st.cl_j = cl_j
    st.ch_V0 = ch_V0
    st.ch_wall_area = ch_wall_area
    st.ch_pref = ch_pref
    st.ch_compliance = ch_compliance
    st.ch_sigma = ch_sigma
    st.ch_length = ch_length
    st.dp_chamber = dp_chamber
    st.dp_base = dp_base
    st.dp_front = dp_front
    st.dp_axis = dp_axis
    st.dp_depth = dp_depth
    st.dp_Vdesign = dp_Vdesign
    st.dp_Vfold = dp_Vfold
    st.dp_damping = dp_damping
    st.dp_tether = dp_tether
    st.td_m1 = td_m1
    st.td_m2 = td_m2
    st.td_k = td_k
    st.td_T0 = td_T0
    st.td_l0 = td_l0
    st.td_c = td_c
    st.td_meff = td_meff
    st.or_a = or_a
    st.or_b = or_b
    st.or_cda = or_cda
    st.vt_chamber = vt_chamber
    st.vt_cda = vt_cda
    st.vt_popen = vt_popen
    st.vt_topen0 = vt_topen0
    st.vt_ramp = vt_ramp
    st.if_chamber = if_chamber
    st.if_off = if_off
    st.if_n = if_n
    st.if_t = if_t
    st.if_mdot = if_mdot
    st.if_T = if_T
    st.gas = gas
    st.amb = amb
    st.grav = grav
    st.eff_active = eff_active
    st.eff_poff = eff_poff
    st.eff_soff = eff_soff
    st.sf_dir = sf_dir
    st.rk_c = rk_c
    st.rk_R = rk_R
    st.rk_u = rk_u
    st.sf_rk_off = sf_rk_off
    st.sf_rk_n = sf_rk_n
    st.sf_rk_Rmax = sf_rk_Rmax
    st.sf_rk_top = sf_rk_top
    st.rb_lobe = rb_lobe
    st.rb_surf = rb_surf
    st.rb_cs0 = rb_cs0
    st.rb_M = rb_M
    return st


@njit(cache=True)
def make_workspace(
    R,
    xb,
    vb,
    wb,
    F,
    Tq,
    acc,
    mk_x,
    mk_v,
    lb_x,
    lb_v,
    sf_x,
    sf_v,
    sf_n,
    sf_F,
    p,
    T,
    m,
    U,
    V,
    Vg,
    dVg,
    C,
    rho,
    mdot,
    edot,
    pf,
    dp,
    cs_h,
    cs_hdot,
    cs_A,
    cs_Adot,
    cs_dVdh,
    cs_n,
    cs_pt,
    cs_vt,
    cs_Fn,
    cl_a2,
    cl_d,
    cl_ddot,
    cl_u,
    cl_pt,
    cl_dx1,
    cl_Fn,
    td_l,
    td_ldot,
    td_u,
    td_kf,
    td_c,
    td_T,
    or_cdf,
    or_mdot,
    vt_cdf,
    vt_mdot,
    vt_topen,
    if_mdot,
    dp_s,
    dp_sdot,
    dp_dVds,
    gap,
    flag,
    rb_n,
    cs_rock,
):
    st = structref.new(workspace_type)
    st.R = R
    st.xb = xb
    st.vb = vb
    st.wb = wb
    st.F = F
    st.Tq = Tq
    st.acc = acc
    st.mk_x = mk_x
    st.mk_v = mk_v
    st.lb_x = lb_x
    st.lb_v = lb_v
    st.sf_x = sf_x
    st.sf_v = sf_v
    st.sf_n = sf_n
    st.sf_F = sf_F
    st.p = p
    st.T = T
    st.m = m
    st.U = U
    st.V = V
    st.Vg = Vg
    st.dVg = dVg
    st.C = C
    st.rho = rho
    st.mdot = mdot
    st.edot = edot
    st.pf = pf
    st.dp = dp
    st.cs_h = cs_h
    st.cs_hdot = cs_hdot
    st.cs_A = cs_A
    st.cs_Adot = cs_Adot
    st.cs_dVdh = cs_dVdh
    st.cs_n = cs_n
    st.cs_pt = cs_pt
    st.cs_vt = cs_vt
    st.cs_Fn = cs_Fn
    st.cl_a2 = cl_a2
    st.cl_d = cl_d
    st.cl_ddot = cl_ddot
    st.cl_u = cl_u
    st.cl_pt = cl_pt
    st.cl_dx1 = cl_dx1
    st.cl_Fn = cl_Fn
    st.td_l = td_l
    st.td_ldot = td_ldot
    st.td_u = td_u
    st.td_kf = td_kf
    st.td_c = td_c
    st.td_T = td_T
    st.or_cdf = or_cdf
    st.or_mdot = or_mdot
    st.vt_cdf = vt_cdf
    st.vt_mdot = vt_mdot
    st.vt_topen = vt_topen
    st.if_mdot = if_mdot
    st.dp_s = dp_s
    st.dp_sdot = dp_sdot
    st.dp_dVds = dp_dVds
    st.gap = gap
    st.flag = flag
    st.rb_n = rb_n
    st.cs_rock = cs_rock
    return st
