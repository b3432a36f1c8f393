r"""The aircraft's body in the structural step: its mass, its momentum balance, and JSBSim's wrench.

**What JSBSim carries.** JSBSim's rigid body holds every flexible wing node as a point mass at its
deformed position, moving with the body, and the rest of the aircraft as a rigid inertia. It integrates
Newton's equation at the current CG and Euler's about it. What it leaves out are the inertial terms of
the flexible parts' motion relative to the body: −Σ mᵢ(a_rel + 2ω × v_rel), their moment, J̇ω and the
relative angular momentum. Fed back one step late those terms destabilise the exchange (the added-mass
instability of staggered schemes: the HALE's wings are 31 % of its mass), so the body takes each
structural step together with the flexible parts.

**The balance** (:class:`MomentumBalance`). Unknown: the change Δs of the body's velocity
s = (v_A, ω) at the reference point A (structural axes) over the step [tₙ, tₙ + h]. The total momentum
T = M₀ s + Σ Πₚ about A, with M₀ the spatial inertia of everything the parts do not carry themselves
and Πₚ each part's momentum, balances in body axes at the mid-point:

.. math::

   T^{n+1} - T^n + h\,X(s_{1/2})\,T_{1/2} = h\,F_{1/2},\qquad
   X(s)\,T = (\omega\times T_P,\ \omega\times T_H + v_A\times T_P).

F is every external load about A: JSBSim's own loads at the step's start (less what it was handed by
the plugin), linearised in Δs to the mid-point; the parts' loads at the mid-point state; the weight
turned to the mid-point attitude and acting at the mid-point CG.

**The parts' terms.** Each part states its share of the balance as 31 numbers (:data:`N_TERMS`):
[0:6] its momentum at the step's end (force-like; moment about A), [6:12] h times its apparent-mass
force (the strips' −M_a dW/dt, which the part's equations carry as inertia), [12:18] its external
loads at the mid-point (force; moment about A), [18] Σ m, [19:22] Σ m x, [22:31] Σ m x xᵀ of the point
masses JSBSim holds for it at the step's end (the mass properties JSBSim integrates the step with).
A part mirrored in the plane of symmetry adds the reflection of its terms (:data:`MIRROR_TERMS`).

**To JSBSim** (:func:`wrench_kernel`): the force and moment about the new shape's CG that take JSBSim's
rigid body (Newton at that CG with its mass, Euler with its inertia, integrating the step with
rectangular Euler) from sⁿ to sⁿ + Δs. With it the total linear and angular momentum change by the
external impulse alone (a free fall conserves them: tests/test_structure.py).

**Mean axes** (:class:`MeanAxes`): the body's motion over the step is JSBSim's, extrapolated with its
rates, and nothing of the parts' relative motion goes back; the plugin hands JSBSim the parts'
flexible-minus-rigid loads one step late.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from flexflight.aero.strip import rigid_jacobian_kernel
from flexflight.rotations import skew

#: the number of a part's terms of the balance (module docstring)
N_TERMS = 31
_S = np.array([1.0, -1.0, 1.0])  # the reflection y -> -y of a polar vector: S v = v * _S
#: the reflection of a (force or linear momentum; moment or angular momentum) pair: diag(S, -S)
MIRROR6 = np.concatenate([_S, -_S])
#: the reflection y -> -y of the 31 terms
MIRROR_TERMS = np.concatenate([MIRROR6, MIRROR6, MIRROR6, [1.0], _S, np.outer(_S, _S).ravel()])
#: the motions symmetric about the x-z plane (v_x, v_z, ω_y): the projection (1 + MIRROR6)/2 as a mask
SYMMETRIC = 0.5 * (1.0 + MIRROR6)
SYMMETRIC_COLUMNS = np.nonzero(SYMMETRIC)[0]
IN_PLANE = np.array([1.0, 0.0, 1.0])  # a vector's part in the plane of symmetry


def mirror66(m):
    """The reflection of a 6x6 spatial matrix (inertia, load derivatives): diag(S, -S) M diag(S, -S)."""
    return m * np.outer(MIRROR6, MIRROR6)


@dataclass(frozen=True)
class MomentumBalance:
    """The body's momentum balance solved with the parts (module docstring). ``fd_step``: the relative step of
    the finite differences of the balance in Δs (its reduced Jacobian); ``drive_step`` of the parts' residuals."""

    fd_step: float = 1e-5
    drive_step: float = 1e-4
    coupled = True


@dataclass(frozen=True)
class MeanAxes:
    """The body's motion prescribed by JSBSim over the step (module docstring)."""

    coupled = False


class MassModel:
    """Mass, CG and inertia about the CG (structural axes) of the aircraft as JSBSim carries it: the rigid parts'
    (``rigid``: mass, CG, inertia about it) and the flexible parts' point ``masses``, undeformed at ``positions0``."""

    def __init__(self, rigid, masses, positions0):
        self.m0, self.c0, self.j0 = float(rigid[0]), np.asarray(rigid[1], float), np.asarray(rigid[2], float)
        self.masses = np.asarray(masses, float)
        self.positions0 = np.asarray(positions0, float)

    def properties(self, positions):
        """(mass, CG, inertia about the CG) with the point masses at ``positions`` (n, 3)."""
        return with_point_masses(self.m0, self.c0, self.j0, self.masses, np.asarray(positions, float))

    def from_terms(self, terms):
        """(mass, CG, inertia about the CG) with the point masses of the summed parts' ``terms``."""
        cg, inertia = np.empty(3), np.empty((3, 3))
        mass_properties_kernel(terms, self.m0, self.c0, self.j0, cg, inertia)
        return self.m0 + terms[18], cg, inertia


def with_point_masses(m0, c0, j0, masses, positions):
    """(mass, CG, inertia about the CG) of a body (mass ``m0``, CG ``c0``, inertia ``j0`` about it) with point
    masses ``masses`` (n,) at ``positions`` (n, 3)."""
    mass = m0 + masses.sum()
    cg = (m0 * c0 + masses @ positions) / mass
    r0 = c0 - cg
    r = positions - cg
    inertia = (j0 + m0 * (r0 @ r0 * np.eye(3) - np.outer(r0, r0))
               + (masses @ np.einsum("ni,ni->n", r, r)) * np.eye(3) - np.einsum("n,ni,nj->ij", masses, r, r))
    return mass, cg, inertia


def spatial_inertia(mass, cg, inertia, point):
    """The 6x6 inertia about ``point`` of a body of ``mass``, ``cg`` and ``inertia`` about the CG: its momentum
    (linear; angular about the point) for the velocity (v_point, ω)."""
    c = skew(np.asarray(cg, float) - point)
    out = np.zeros((6, 6))
    out[:3, :3] = mass * np.eye(3)
    out[:3, 3:] = -mass * c
    out[3:, :3] = mass * c
    out[3:, 3:] = inertia - mass * c @ c
    return out


def point_inertia(masses, positions, point, rotary=None):
    """The 6x6 spatial inertia about ``point`` of point masses at ``positions``, plus a rotary inertia (3x3)."""
    rho = np.asarray(positions, float) - point
    mr = masses @ rho
    out = np.zeros((6, 6))
    out[:3, :3] = masses.sum() * np.eye(3)
    out[:3, 3:] = -skew(mr)
    out[3:, :3] = skew(mr)
    out[3:, 3:] = (masses @ np.einsum("ni,ni->n", rho, rho)) * np.eye(3) - np.einsum("n,ni,nj->ij", masses, rho, rho)
    if rotary is not None:
        out[3:, 3:] += rotary
    return out


# ---------------------------------------------------------------------- compiled pieces
@njit(cache=True)
def cross3(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit(cache=True)
def momentum_kernel(v6, mass, frames, pos, nodes, point, out):
    """out (6,) = Σ over ``nodes`` of (C M v, ρ × C M v[:3] + C M v[3:]): the lumped 6x6 masses ``mass``
    (k, 6, 6) times the local velocities ``v6`` (k, 6), turned by the node frames ``frames`` to structural
    axes, with their moment about ``point`` (ρ = pos − point)."""
    for k in range(6):
        out[k] = 0.0
    lm = np.empty(6)
    for j in range(nodes.shape[0]):
        n = nodes[j]
        for r in range(6):
            acc = 0.0
            for c in range(6):
                acc += mass[j, r, c] * v6[j, c]
            lm[r] = acc
        px = frames[n, 0, 0] * lm[0] + frames[n, 0, 1] * lm[1] + frames[n, 0, 2] * lm[2]
        py = frames[n, 1, 0] * lm[0] + frames[n, 1, 1] * lm[1] + frames[n, 1, 2] * lm[2]
        pz = frames[n, 2, 0] * lm[0] + frames[n, 2, 1] * lm[1] + frames[n, 2, 2] * lm[2]
        hx = frames[n, 0, 0] * lm[3] + frames[n, 0, 1] * lm[4] + frames[n, 0, 2] * lm[5]
        hy = frames[n, 1, 0] * lm[3] + frames[n, 1, 1] * lm[4] + frames[n, 1, 2] * lm[5]
        hz = frames[n, 2, 0] * lm[3] + frames[n, 2, 1] * lm[4] + frames[n, 2, 2] * lm[5]
        rx, ry, rz = pos[n, 0] - point[0], pos[n, 1] - point[1], pos[n, 2] - point[2]
        out[0] += px
        out[1] += py
        out[2] += pz
        out[3] += ry * pz - rz * py + hx
        out[4] += rz * px - rx * pz + hy
        out[5] += rx * py - ry * px + hz


@njit(cache=True)
def add_loads_kernel(frames, pos, loads, nodes, scale, point, out):
    """Adds to ``out`` (6,) ``scale`` times the local ``loads`` (k, 6) on ``nodes`` of ``frames``/``pos`` turned to
    structural axes: their force and their moment about ``point``."""
    f = np.empty(3)
    m = np.empty(3)
    for i in range(loads.shape[0]):
        n = nodes[i]
        for r in range(3):
            f[r] = scale * (frames[n, r, 0] * loads[i, 0] + frames[n, r, 1] * loads[i, 1] + frames[n, r, 2] * loads[i, 2])
            m[r] = scale * (frames[n, r, 0] * loads[i, 3] + frames[n, r, 1] * loads[i, 4] + frames[n, r, 2] * loads[i, 5])
        rx, ry, rz = pos[n, 0] - point[0], pos[n, 1] - point[1], pos[n, 2] - point[2]
        out[0] += f[0]
        out[1] += f[1]
        out[2] += f[2]
        out[3] += ry * f[2] - rz * f[1] + m[0]
        out[4] += rz * f[0] - rx * f[2] + m[1]
        out[5] += rx * f[1] - ry * f[0] + m[2]


@njit(cache=True)
def loads_and_masses_kernel(frames, pos, loads, strip_nodes, masses, mass_frames, mass_pos, mass_offsets, point, out):
    """A wing's terms [12:31] (module docstring): the strips' local ``loads`` (na, 6) on nodes ``strip_nodes`` of
    ``frames``/``pos`` turned to structural axes and summed about ``point``; the point ``masses`` at their nodes'
    mass centres, ``mass_pos`` (n, 3) plus ``mass_frames`` (n, 3, 3) times the local ``mass_offsets`` (n, 3):
    Σ m, Σ m x, Σ m x xᵀ."""
    for k in range(12, 31):
        out[k] = 0.0
    add_loads_kernel(frames, pos, loads, strip_nodes, 1.0, point, out[12:18])
    x = np.empty(3)
    for n in range(masses.shape[0]):
        mn = masses[n]
        out[18] += mn
        for r in range(3):
            x[r] = mass_pos[n, r] + (mass_frames[n, r, 0] * mass_offsets[n, 0] + mass_frames[n, r, 1] * mass_offsets[n, 1]
                                     + mass_frames[n, r, 2] * mass_offsets[n, 2])
        for r in range(3):
            out[19 + r] += mn * x[r]
            for q in range(3):
                out[22 + 3 * r + q] += mn * x[r] * x[q]


@njit(cache=True)
def rigid_field_kernel(frames, pos, nodes, point, s, v6):
    """v6 (k, 6): the local (V, Ω) of ``nodes`` in the rigid-body motion ``s`` = (v at ``point``, ω), their
    frames ``frames`` and positions ``pos`` (structural axes)."""
    w0, w1, w2 = s[3], s[4], s[5]
    for j in range(nodes.shape[0]):
        n = nodes[j]
        rx, ry, rz = pos[n, 0] - point[0], pos[n, 1] - point[1], pos[n, 2] - point[2]
        vx = s[0] + w1 * rz - w2 * ry
        vy = s[1] + w2 * rx - w0 * rz
        vz = s[2] + w0 * ry - w1 * rx
        for k in range(3):  # Cᵀ v, Cᵀ ω
            v6[j, k] = frames[n, 0, k] * vx + frames[n, 1, k] * vy + frames[n, 2, k] * vz
            v6[j, 3 + k] = frames[n, 0, k] * w0 + frames[n, 1, k] * w1 + frames[n, 2, k] * w2


@njit(cache=True)
def mass_properties_kernel(terms, m_r, c_r, j_r, cg, inertia):
    """The CG ``cg`` and the inertia about it ``inertia`` of the rigid parts (mass ``m_r``, CG ``c_r``, inertia
    ``j_r`` about it) with the point masses whose sums are ``terms[18:31]``: :func:`with_point_masses` expanded."""
    total = m_r + terms[18]
    for r in range(3):
        cg[r] = (m_r * c_r[r] + terms[19 + r]) / total
    r0 = c_r - cg
    tr = 0.0
    p = np.empty((3, 3))  # Σ m (x - cg)(x - cg)ᵀ
    for r in range(3):
        for q in range(3):
            p[r, q] = terms[22 + 3 * r + q] - terms[19 + r] * cg[q] - cg[r] * terms[19 + q] + terms[18] * cg[r] * cg[q]
        tr += p[r, r]
    r0r0 = r0[0] * r0[0] + r0[1] * r0[1] + r0[2] * r0[2]
    for r in range(3):
        for q in range(3):
            inertia[r, q] = j_r[r, q] - m_r * r0[r] * r0[q] - p[r, q]
        inertia[r, r] += m_r * r0r0 + tr


#: the layout of the balance's per-step vector (:func:`balance_kernel`): s_a, Tⁿ, the fixed loads, the start's CG,
#: the mass, gravity, h, JSBSim's loads' derivatives at the mid-point (6x6, row-major; zero: none)
STEP_VECTOR = 62
#: the layout of the balance's outputs: b, the parts' loads less the apparent-mass force, the weight's change, the
#: new shape's CG and inertia (3x3), the mid-point weight and CG
BALANCE_OUTPUTS = 36


@njit(cache=True)
def balance_kernel(terms, ds, consts, step, out):
    """The balance b (6,) (module docstring) from the parts' summed ``terms`` for the body's velocity change ``ds``;
    ``consts``: (the rigid parts' mass, CG, inertia about it, M0, the reference point); ``step``: the step's vector
    (:data:`STEP_VECTOR`); into ``out`` (:data:`BALANCE_OUTPUTS`): b, the parts' loads less the apparent-mass force,
    the weight's change to the mid-point, the new shape's CG and inertia about it, the mid-point weight and CG. The
    fixed loads are JSBSim's at the mid-point (linearised in Δs), with m g at the start's CG."""
    m_r, c_r, j_r, m0, ref = consts.args
    s_a, t_n, f0, cg_n = step[0:6], step[6:12], step[12:18], step[18:21]
    mass, gravity, h = step[21], step[22:25], step[25]
    b, loads, weight, cg_end = out[0:6], out[6:12], out[12:18], out[18:21]
    j_end, w_g, cg_mid = out[21:30].reshape((3, 3)), out[30:33], out[33:36]
    f_fixed = np.empty(6)
    for r in range(6):
        acc = f0[r]
        for q in range(6):
            acc += step[26 + 6 * r + q] * ds[q]
        f_fixed[r] = acc
    s_mid = s_a + 0.5 * ds
    v_mid, w_mid = s_mid[:3], s_mid[3:]
    g_mid = gravity - 0.5 * h * cross3(w_mid, gravity)
    t_end = m0 @ (s_a + ds) + terms[0:6]
    t_mid = 0.5 * (t_n + t_end)
    turn_p = cross3(w_mid, t_mid[:3])
    turn_h = cross3(w_mid, t_mid[3:]) + cross3(v_mid, t_mid[:3])
    for k in range(6):
        loads[k] = terms[12 + k] - terms[6 + k] / h
    mass_properties_kernel(terms, m_r, c_r, j_r, cg_end, j_end)
    # the weight at the mid-point: turned to its attitude, at the CG half-way to the new shape's
    for r in range(3):
        cg_mid[r] = 0.5 * (cg_n[r] + cg_end[r])
        w_g[r] = mass * g_mid[r]
    dg = w_g - mass * gravity
    wm = cross3(cg_n - ref, dg) + cross3(cg_mid - cg_n, w_g)
    for r in range(3):
        weight[r] = dg[r]
        weight[3 + r] = wm[r]
    for r in range(3):
        b[r] = t_end[r] - t_n[r] + h * turn_p[r] - h * (f_fixed[r] + loads[r] + weight[r])
        b[3 + r] = t_end[3 + r] - t_n[3 + r] + h * turn_h[r] - h * (f_fixed[3 + r] + loads[3 + r] + weight[3 + r])


@njit(cache=True)
def fixed_loads_kernel(mass, j_n, sdot, s_n, wrench, cg, ref, given, other, m0, s_a, pi_n, h, g_norm, ds0, f_fixed,
                       t_n):
    """The step's fixed data from JSBSim's body velocity ``s_n`` = (v_cg, ω) and rates ``sdot`` (structural
    axes): the extrapolated change ``ds0`` = h ṡ at the reference point; JSBSim's loads (Newton at its CG, Euler
    about it: m v̇ + m ω × v, J ω̇ + ω × J ω) less the ``wrench`` and the loads ``given`` it was handed besides,
    about the reference point, plus the step's ``other`` loads (``f_fixed``); the momentum ``t_n`` = M0 s_a + Π.
    Returns the balance's scale max(‖h loads‖, 1e-3 ‖t_n‖, m ‖g‖ h)."""
    r = np.empty(3)
    for k in range(3):
        r[k] = ref[k] - cg[k]
    wd = sdot[3:]
    ds0[:3] = h * (sdot[:3] + cross3(wd, r))
    ds0[3:] = h * wd
    w = s_n[3:]
    jw = j_n @ w
    loads = np.empty(6)
    loads[:3] = mass * (sdot[:3] + cross3(w, s_n[:3])) - wrench[:3]
    loads[3:] = j_n @ wd + cross3(w, jw) - wrench[3:]
    loads[3:] -= cross3(r, loads[:3])  # about the reference point
    for k in range(6):
        f_fixed[k] = loads[k] - given[k] + other[k]
    t = m0 @ s_a
    for k in range(6):
        t_n[k] = t[k] + pi_n[k]
    return max(h * np.sqrt(loads @ loads), 1e-3 * np.sqrt(t_n @ t_n), mass * g_norm * h, 1e-300)


@njit(cache=True)
def wrench_kernel(h, mass, cg_end, j_end, s_a, ds, s_n, ref, given, w_g, cg_mid, out):
    """The wrench about the new shape's CG into ``out``: what JSBSim's rigid body (Newton at that CG with its
    mass, Euler with ``j_end``) needs to go from ``s_n`` to the step's end s_a + Δs over h, less the other loads
    over the step ``given`` (force; moment about the reference point) with the mid-point weight ``w_g`` at
    ``cg_mid`` taken out (JSBSim applies it at its CG)."""
    w_end = s_a[3:] + ds[3:]
    v_end = s_a[:3] + ds[:3] + cross3(w_end, cg_end - ref)
    w_n = s_n[3:]
    v_mid, w_mid = 0.5 * (s_n[:3] + v_end), 0.5 * (w_n + w_end)
    jw = j_end @ w_mid
    out[:3] = mass * ((v_end - s_n[:3]) / h + cross3(w_mid, v_mid)) - given[:3]
    other_f = given[:3] - w_g
    other_m = given[3:] - cross3(cg_mid - ref, w_g)
    out[3:] = j_end @ (w_end - w_n) / h + cross3(w_mid, jw) - (other_m + cross3(ref - cg_end, other_f))


# ---------------------------------------------------------------------- the step's body, one call each
#: the layout of :func:`body_start_kernel`'s output: the mass, the CG (3), the inertia about it (9, row-major), the
#: reference point's velocity s_a (6)
BODY_START = 19


@njit(cache=True)
def body_start_kernel(sums, consts, s_n, start):
    """The body at the step's start from the parts' point-mass ``sums`` (terms [18:31]) and JSBSim's velocity ``s_n``
    = (v_cg, ω) at its CG, into ``start`` (:data:`BODY_START`); ``consts`` the balance's
    (:func:`balance_kernel`)."""
    m_r, c_r, j_r, _, ref = consts.args
    cg = start[1:4]
    mass_properties_kernel(sums, m_r, c_r, j_r, cg, start[4:13].reshape((3, 3)))
    start[0] = m_r + sums[18]
    w = s_n[3:]
    v = s_n[:3] + cross3(w, ref - cg)
    for k in range(3):
        start[13 + k] = v[k]
        start[16 + k] = w[k]


@njit(cache=True)
def body_fixed_kernel(consts, start, sdot, s_n, wrench, given, other, pi_n, h, gravity, with_rest, rest, delta, wind,
                      columns, symmetric, n_sub, step, ds0, k_jsb):
    """The balance's per-step vector ``step`` (:data:`STEP_VECTOR`) from the body at the start (``start``,
    :func:`body_start_kernel`): :func:`fixed_loads_kernel`'s fixed loads and Tⁿ, and, ``with_rest``, JSBSim's own
    loads' derivatives — the quasi-steady strips ``rest`` (frames, offsets, geometry, polar, width, density) with the
    flap deflections ``delta``, by central differences in ``columns`` (:func:`~flexflight.aero.strip.rigid_jacobian_kernel`)
    at the extrapolated mid-point s_a + ds0/2 in ``wind`` — half of them for the mid-point, (N − 1)/(2N) of them what
    JSBSim's ``n_sub`` Euler steps apply (``k_jsb``); ``symmetric``: their symmetric motions' part. Writes ``ds0``;
    returns the balance's scale."""
    _, _, _, m0, ref = consts.args
    mass, cg, s_a = start[0], start[1:4], start[13:19]
    j_n = start[4:13].reshape((3, 3))
    g_norm = np.sqrt(gravity[0] * gravity[0] + gravity[1] * gravity[1] + gravity[2] * gravity[2])
    scale = fixed_loads_kernel(mass, j_n, sdot, s_n, wrench, cg, ref, given, other, m0, s_a, pi_n, h, g_norm, ds0,
                               step[12:18], step[6:12])
    for k in range(6):
        step[k] = s_a[k]
    for k in range(3):
        step[18 + k] = cg[k]
        step[22 + k] = gravity[k]
    step[21], step[25] = mass, h
    for i in range(6):
        for j in range(6):
            step[26 + 6 * i + j] = 0.0
            k_jsb[i, j] = 0.0
    if with_rest:
        frames, r, geom, polar, width, rho = rest.args
        s = s_a + 0.5 * ds0
        jac = np.zeros((6, 6))
        rigid_jacobian_kernel(frames, r, s[:3], s[3:], wind, delta, geom, polar, width, rho, columns, jac)
        factor = (n_sub - 1) / (2.0 * n_sub)
        for i in range(6):
            for j in range(6):
                k = jac[i, j]
                if symmetric:
                    k = k * SYMMETRIC[i] * SYMMETRIC[j]
                step[26 + 6 * i + j] = 0.5 * k
                k_jsb[i, j] = factor * k
    return scale


@njit(cache=True)
def balance_residual_kernel(total, ds, consts, step, out, b, symmetric):
    """:func:`balance_kernel`, b also into ``b``; returns the norm of b (of its symmetric part if ``symmetric``: the
    antisymmetric motions are not solved for)."""
    balance_kernel(total, ds, consts, step, out)
    acc = 0.0
    for k in range(6):
        b[k] = out[k]
        bk = out[k] * SYMMETRIC[k] if symmetric else out[k]
        acc += bk * bk
    return np.sqrt(acc)


@njit(cache=True)
def balance_update_kernel(total, ds, consts, step, out, jac_inv, u, dz, symmetric):
    """The body's part of the block Gauss–Seidel–Newton update: the balance at the parts' half-step (``total``), then
    δ = −J⁻¹ b (its symmetric part if ``symmetric``), the parts following: dz[:n] += U δ, dz[n:] = −δ."""
    balance_kernel(total, ds, consts, step, out)
    dds = np.empty(6)
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc -= jac_inv[i, j] * out[j]
        dds[i] = acc * SYMMETRIC[i] if symmetric else acc
    n = u.shape[0]
    for r in range(n):
        acc = 0.0
        for j in range(6):
            acc += u[r, j] * dds[j]
        dz[r] += acc
    for j in range(6):
        dz[n + j] = -dds[j]


@njit(cache=True)
def body_end_kernel(total, ds, consts, step, out, k_jsb, s_n, wrench):
    """The converged step's balance outputs (``out``, :func:`balance_kernel` at the parts' summed ``total`` and
    ``ds``) and JSBSim's wrench into ``wrench`` (:func:`wrench_kernel`): the loads over the step are JSBSim's own at
    the start, what its Euler steps apply of their change (``k_jsb`` Δs), the parts' and the weight's change."""
    balance_kernel(total, ds, consts, step, out)
    _, _, _, _, ref = consts.args
    given = np.empty(6)
    for i in range(6):
        acc = step[12 + i] + out[6 + i] + out[12 + i]
        for j in range(6):
            acc += k_jsb[i, j] * ds[j]
        given[i] = acc
    wrench_kernel(step[25], step[21], out[18:21], out[21:30].reshape((3, 3)), step[0:6], ds, s_n, ref, given,
                  out[30:33], out[33:36], wrench)
