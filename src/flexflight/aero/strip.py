r"""Strip aerodynamics on the deformed intrinsic beam.

Every beam node on a lifting surface carries one strip: the aerofoil section of its
dual cell (width = half of each attached surface element). Its kinematics come
straight from the intrinsic states -- the node's velocity :math:`V` and angular
velocity :math:`\Omega` in its own deformed frame -- and the air's velocity there
is the free stream :math:`C^T w_\infty` plus the gust :math:`C^T w_g(x_{LE}, t)`
sampled at the strip's current leading edge (so a long or swept wing meets a gust
strip by strip). With :math:`c` the chord direction (leading to trailing edge),
:math:`n` the lift direction and :math:`p = n\times c` the nose-up axis, all constant
in the section frame, and :math:`r_\xi = (\xi - \xi_{ea})\,\mathrm{chord}\;c` the
position of chord fraction :math:`\xi` relative to the beam reference line:

* tangential speed :math:`u_t = (C^T(w_\infty + w_g) - V - \Omega\times r_{3/4})\cdot c`;
* motion-induced normal velocity at three-quarter chord
  :math:`w_{3/4} = (C^T w_\infty - V - \Omega\times r_{3/4})\cdot n`, through
  Wagner's function (R.T. Jones, two states) or Peters' finite-state inflow;
* gust normal velocity :math:`w_g = C^T w_g \cdot n` through Küssner's function (two states);
* effective angle :math:`\alpha = \arctan(w_{eff}/u_t)`, speed :math:`U^2 = u_t^2 + w_{eff}^2`;
  lift along :math:`(u_t n - w_{eff} c)/U`, drag along :math:`(u_t c + w_{eff} n)/U`, both at the
  aerodynamic centre, plus the pitching moment :math:`\tfrac12\rho U^2 \mathrm{chord}^2 c_m\,p`;
* apparent mass (Theodorsen's non-circulatory terms): the lift
  :math:`\pi\rho b^2\,\dot w_{1/2}` at mid-chord and the moment
  :math:`-\pi\rho b^3(u_t\omega/2 + b\dot\omega/8)` about it, :math:`\omega = \Omega\cdot p`. The
  acceleration parts form a constant added-mass matrix that joins the structural mass
  in ``E``; the rest, :math:`-\pi\rho b^2 (\Omega\times C^T w_\infty)\cdot n`, is a load.

Linearised about a straight strip in a uniform stream these are exactly Theodorsen's
loads with C(k) replaced by the chosen state-space approximation (tested). The states
obey :math:`\dot z_j = w - \beta_j (u_t/b) z_j`, and
:math:`w_{eff} = (1 - \sum A_j) w + \sum_j A_j \beta_j (u_t/b) z_j`. Attached-flow strip
theory needs :math:`u_t > 0` (no reversed flow); stall is a quasi-static blend
(``alpha_stall``) to the flat plate, :math:`c_l = \sin 2\alpha`, :math:`c_d = c_{d0} + 2\sin^2\alpha`.
"""

from __future__ import annotations

import math
from itertools import repeat

import numpy as np
from numba import njit

from flexflight.aero import dynamic_stall
from flexflight.aero.dynamic_stall import lb_kernel
from flexflight.aero.polar import table_lookup, table_row
from flexflight.aero.unsteady import KUSSNER, WAGNER, peters_matrices
from flexflight.errors import InputError
from flexflight.rotations import cross

_AXES = {"+x2": (1, 1.0), "-x2": (1, -1.0), "+x3": (2, 1.0), "-x3": (2, -1.0)}
#: width of the stall blend [rad]
STALL_BLEND = np.radians(1.0)
#: smallest tangential speed used in the angle of attack [m/s] (no reversed-flow model)
U_FLOOR = 1e-6


def _section_vector(name: str) -> np.ndarray:
    axis, sign = _AXES[name]
    v = np.zeros(3)
    v[axis] = sign
    return v


def resultant(frames, positions, loads, ref):
    """Strip loads (local frames) as global forces per strip, and their total force and moment about ``ref``.

    ``frames`` (na, 3, 3) and ``positions`` (na, 3) of the strips' nodes, ``loads`` (na, 6);
    returns (forces (na, 3), force (3,), moment (3,)).
    """
    f = np.empty((len(loads), 3))
    total = np.empty(6)
    resultant_kernel(np.ascontiguousarray(frames, dtype=float), np.ascontiguousarray(positions, dtype=float),
                      np.ascontiguousarray(loads, dtype=float), np.asarray(ref, float), f, total)
    return f, total[:3], total[3:]


@njit(cache=True)
def resultant_kernel(frames, positions, loads, ref, f, total):
    """:func:`resultant`: the global forces ``f`` (na, 3) and the total (force; moment about ``ref``)."""
    for k in range(6):
        total[k] = 0.0
    for i in range(loads.shape[0]):
        m = np.empty(3)
        for r in range(3):
            f[i, r] = frames[i, r, 0] * loads[i, 0] + frames[i, r, 1] * loads[i, 1] + frames[i, r, 2] * loads[i, 2]
            m[r] = frames[i, r, 0] * loads[i, 3] + frames[i, r, 1] * loads[i, 4] + frames[i, r, 2] * loads[i, 5]
        rx, ry, rz = positions[i, 0] - ref[0], positions[i, 1] - ref[1], positions[i, 2] - ref[2]
        total[0] += f[i, 0]
        total[1] += f[i, 1]
        total[2] += f[i, 2]
        total[3] += ry * f[i, 2] - rz * f[i, 1] + m[0]
        total[4] += rz * f[i, 0] - rx * f[i, 2] + m[1]
        total[5] += rx * f[i, 1] - ry * f[i, 0] + m[2]


#: every component of (v_ref, omega): :meth:`StripAero.rigid_motion_jacobian`'s full Jacobian
ALL_COLUMNS = np.arange(6)


class StripAero:
    """Strips on the nodes of an intrinsic-beam discretisation (``beam``), for one air density.

    Attributes (per strip, ``na`` strips): ``nodes`` (beam node indices), ``width``,
    ``chord``, ``b`` (semichord), ``c``, ``n``, ``p`` (unit vectors, node frame),
    ``r_ac``, ``r_34``, ``r_mid``, ``r_le`` (offsets from the reference line, node frame),
    polar coefficients, ``flap`` (index into ``flap_names`` or -1). ``n_z`` states per strip:
    ``n_motion`` circulatory (Wagner 2, Peters N, quasi-steady 0) then ``n_gust`` (Küssner 2).
    """

    def __init__(self, beam, aero, *, density: float | None = None, unsteady: str | None = None,
                 stall: str | None = None):
        model = beam.model
        self.beam = beam
        self.rho = aero.density if density is None else float(density)
        #: sample the gust at x - wind t (a clamped wing in a stream); False: at x (the caller's frame)
        self.gust_in_air_mass = True
        self.unsteady = aero.unsteady if unsteady is None else unsteady
        #: "quasi_static" (the surfaces' alpha_stall blend) or "leishman_beddoes"
        self.stall = aero.stall if stall is None else stall
        self.leishman_beddoes = aero.leishman_beddoes
        names = [m.name for m in model.members]
        nn = beam.n_nodes
        width = np.zeros(nn)
        owner = -np.ones(nn, dtype=int)
        vec_c = np.zeros((nn, 3))
        vec_n = np.zeros((nn, 3))
        flap_names = sorted({s.flap for s in aero.surfaces if s.flap})
        for si, surf in enumerate(aero.surfaces):
            idx = [names.index(m) for m in surf.members]
            elems = np.nonzero(np.isin(beam.elem_member, idx))[0]
            if not len(elems):
                raise InputError(model.source, f"aero.surfaces.{surf.name}.members", "members with elements")
            cs, ns = _section_vector(surf.chord_direction), _section_vector(surf.lift_direction)
            for end, rot in ((0, beam.rot_a), (1, beam.rot_b)):
                nodes = beam.connectivity[elems, end]
                np.add.at(width, nodes, 0.5 * beam.ds[elems])
                fresh = owner[nodes] < 0
                owner[nodes[fresh]] = si
                vec_c[nodes[fresh]] = rot[elems[fresh]] @ cs
                vec_n[nodes[fresh]] = rot[elems[fresh]] @ ns
        self.nodes = np.nonzero(owner >= 0)[0]
        own = owner[self.nodes]
        surfs = aero.surfaces
        self.surface_names = [s.name for s in surfs]
        self.strip_surface = own
        self.width = width[self.nodes]
        pick = lambda attr: np.array([getattr(surfs[i], attr) for i in own], dtype=float)  # noqa: E731
        self.chord = pick("chord")
        self.b = 0.5 * self.chord
        self.c, self.n = vec_c[self.nodes], vec_n[self.nodes]
        self.p = cross(self.n, self.c)
        ea = pick("elastic_axis")
        off = lambda xi: ((xi - ea) * self.chord)[:, None] * self.c  # noqa: E731
        self.r_ac = off(pick("aerodynamic_centre"))
        self.r_34, self.r_mid, self.r_le = off(0.75), off(0.5), off(0.0)
        self.cl0, self.cla, self.cd0 = pick("cl0"), pick("cl_alpha"), pick("cd0")
        self.cd2, self.cm0 = pick("cd2"), pick("cm0")
        self.alpha_stall = np.array([np.nan if surfs[i].alpha_stall is None else surfs[i].alpha_stall for i in own])
        #: each strip's section polar table (a flexflight.model.Polar) or None (the linear polar)
        self.polar_tables = np.array([surfs[i].polar for i in own] + [None], dtype=object)[:-1]
        self.viscosity = np.full(len(own), float(aero.viscosity))
        eff = np.array([surfs[i].flap_effectiveness() for i in own])
        self.cl_delta, self.cm_delta = eff[:, 0], eff[:, 1]
        self.flap_names = flap_names
        self.flap = np.array([flap_names.index(surfs[i].flap) if surfs[i].flap else -1 for i in own])
        self.na = len(self.nodes)

        if self.unsteady == "wagner":
            self.n_motion, self.n_gust = 2, 2
        elif self.unsteady == "peters":
            self.peters = peters_matrices(aero.peters_states)
            self.n_motion, self.n_gust = aero.peters_states, 2
        else:
            self.n_motion, self.n_gust = 0, 0
        if self.stall == "leishman_beddoes":
            self.n_stall = dynamic_stall.N_STATES
        elif self.stall == "quasi_static":
            self.n_stall = 0
        else:
            raise ValueError(f"stall is 'quasi_static' or 'leishman_beddoes', not {self.stall!r}")
        self.n_z = self.n_motion + self.n_gust + self.n_stall
        # Theodorsen's apparent mass as a 6x6 matrix per strip (local frame, per unit length x width):
        # pi rho b^2 g g^T + pi rho b^4/8 [0; p][0; p]^T, g = [n; r_mid x n]
        g = np.concatenate([self.n, cross(self.r_mid, self.n)], axis=1)
        pp = np.concatenate([np.zeros_like(self.p), self.p], axis=1)
        k1 = np.pi * self.rho * self.b ** 2 * self.width
        self.added_mass = (k1[:, None, None] * g[:, :, None] * g[:, None, :]
                           + (k1 * self.b ** 2 / 8)[:, None, None] * pp[:, :, None] * pp[:, None, :])
        # Peters: A lambda_dot + c g34^T v_dot = ... (the acceleration part of w_3/4 dot)
        self.g34 = np.concatenate([self.n, cross(self.r_34, self.n)], axis=1)
        self._prepare()

    _PER_STRIP = ("nodes", "strip_surface", "width", "chord", "b", "c", "n", "p", "r_ac", "r_34", "r_mid", "r_le",
                  "cl0", "cla", "cd0", "cd2", "cm0", "alpha_stall", "cl_delta", "cm_delta", "added_mass", "g34",
                  "polar_tables", "viscosity")

    @classmethod
    def concatenate(cls, parts: list["StripAero"]) -> "StripAero":
        """One quasi-steady strip set made of several (same density): one evaluation instead of one
        per part. Its ``nodes`` index the parts' own beams (it has no beam of its own)."""
        if (any(p.unsteady != "quasi_steady" or p.n_stall for p in parts)
                or len({p.rho for p in parts}) != 1):
            raise ValueError("only quasi-steady, quasi-static-stall strip sets of one density concatenate")
        out = cls.__new__(cls)
        out.beam, out.rho, out.gust_in_air_mass, out.unsteady = None, parts[0].rho, parts[0].gust_in_air_mass, "quasi_steady"
        out.stall, out.leishman_beddoes = "quasi_static", parts[0].leishman_beddoes
        out.n_motion = out.n_gust = out.n_z = out.n_stall = 0
        for attr in cls._PER_STRIP:
            setattr(out, attr, np.concatenate([getattr(p, attr) for p in parts]))
        out.surface_names = [n for p in parts for n in p.surface_names]
        offsets = np.cumsum([0] + [len(p.surface_names) for p in parts[:-1]])
        out.strip_surface = np.concatenate([p.strip_surface + o for p, o in zip(parts, offsets)])
        out.flap_names = sorted({n for p in parts for n in p.flap_names})
        out.flap = np.concatenate([np.array([-1 if k < 0 else out.flap_names.index(p.flap_names[k]) for k in p.flap],
                                            dtype=int) for p in parts])
        out.na = len(out.width)
        out._prepare()
        return out

    def _prepare(self):
        """Constant per-strip arrays of :meth:`evaluate`, derived once from the geometry and polars:
        ``_geometry`` (na, 24) the unit vectors c, n, p and the products r_3/4 x c, r_3/4 x n,
        r_ac x n, r_ac x c, r_mid x n; ``_polar`` (na, 33 or more) the semichord, polar, stall angle (inf:
        no stall) and load factors, then the number of dynamic-stall states (0: quasi-static stall) and that
        model's constants (:func:`flexflight.aero.dynamic_stall.parameter_row`), then the strip's section
        table (:func:`flexflight.aero.polar.table_row`, zeros for none; rows padded to the longest);
        ``_model`` the unsteady model's code and constants."""
        c, n, p = self.c, self.n, self.p
        self._geometry = np.ascontiguousarray(np.concatenate(
            [c, n, p, cross(self.r_34, c), cross(self.r_34, n), cross(self.r_ac, n), cross(self.r_ac, c),
             cross(self.r_mid, n)], axis=1), dtype=float)
        half = 0.5 * self.rho * self.chord * self.width
        k1 = np.pi * self.rho * self.b ** 2 * self.width
        stall = ~np.isnan(self.alpha_stall) & (self.n_stall == 0)
        lb = np.stack([dynamic_stall.parameter_row(self.leishman_beddoes, a, c)
                       for a, c in zip(self.cla, self.cl0)]) if self.na else np.zeros((0, 14))
        tables = [table_row(t, v) for t, v in zip(self.polar_tables, self.viscosity)]
        width = max((len(t) for t in tables), default=0)
        tab = np.zeros((self.na, width))
        for i, t in enumerate(tables):
            tab[i, : len(t)] = t
        self._polar = np.ascontiguousarray(np.concatenate([np.stack(
            [self.b, self.cl0, self.cla, self.cd0, self.cd2, self.cm0, self.cl_delta, self.cm_delta,
             np.where(stall, self.alpha_stall, np.inf), stall.astype(float), half, half * self.chord, k1,
             -k1 * self.b * 0.5, np.full(self.na, float(self.n_stall))], axis=1), lb, tab], axis=1), dtype=float)
        self._width = np.ascontiguousarray(self.width, dtype=float)
        if self.unsteady == "wagner":  # w_eff = direct w + (u_t/b) sum_j A_j beta_j z_j; z_j' = w - beta_j (u_t/b) z_j
            beta = np.array(WAGNER.beta + KUSSNER.beta)
            ab = np.array(WAGNER.A + KUSSNER.A) * beta
            self._model = (1, np.concatenate([[WAGNER.direct], beta, ab]))
        elif self.unsteady == "peters":
            _, pb, pc = self.peters
            kb = np.array(KUSSNER.beta)
            self._model = (2, np.concatenate([pb, pc, kb, np.array(KUSSNER.A) * kb]).astype(float))
        else:
            self._model = (0, np.zeros(0))

    def rest_states(self, alpha=0.0):
        """(na, n_z) states of strips held at the effective angles ``alpha`` (scalar or (na,)) for ever: zero
        but for the dynamic-stall states (:func:`flexflight.aero.dynamic_stall.rest_states`)."""
        z = np.zeros((self.na, self.n_z))
        if self.n_stall:
            for i, a in enumerate(np.broadcast_to(np.asarray(alpha, float), (self.na,))):
                z[i, self.n_z - self.n_stall:] = dynamic_stall.rest_states(a, self._polar[i, 15:29])
        return z

    def kernel_data(self):
        """The strips' constant arrays as the compiled strip kernels take them: (geometry (na, 24), polar (na, 14),
        width (na,), unsteady model code, circulatory states per strip, the model's constants, density)."""
        code, consts = self._model
        return self._geometry, self._polar, self._width, code, self.n_motion, consts, self.rho

    # ------------------------------------------------------------------ the strip loads
    def local_flow(self, frames, positions, wind, gust, t):
        """Free-stream and gust air velocities in every strip's frame, (na, 3) each.

        The gust field is sampled in the frame of the air mass that carries the free stream:
        a point at x is at x - wind t there (a clamped wing in a stream is flown through the
        gust at the stream's speed; with no free stream, e.g. in flight, the frames agree)."""
        frames, positions = np.asarray(frames), np.asarray(positions)
        wind = np.asarray(wind)
        dtype = np.dtype(complex if any(a.dtype.kind == "c" for a in (frames, positions, wind)) else float)
        frames = np.ascontiguousarray(frames, dtype=dtype)
        a_loc = np.empty((self.na, 3), dtype)
        to_local_kernel(frames, np.ascontiguousarray(np.broadcast_to(wind, (1, 3)), dtype=dtype), a_loc)
        if gust is None:
            return a_loc, np.zeros_like(a_loc), None
        x_le = np.empty((self.na, 3), dtype)
        leading_edges_kernel(frames, np.ascontiguousarray(positions, dtype=dtype), np.arange(self.na), self.r_le, x_le)
        g_glob = self.gust_at(gust, x_le, wind, t)
        g_loc = np.empty((self.na, 3), dtype)
        to_local_kernel(frames, np.ascontiguousarray(g_glob, dtype=dtype), g_loc)
        return a_loc, g_loc, g_glob

    def gust_at(self, gust, x_le, wind, t):
        """The gust's global velocity at the leading edges ``x_le`` (na, 3), in the air mass's frame
        (see :meth:`local_flow`)."""
        if not self.gust_in_air_mass and x_le.dtype == np.float64:
            return np.asarray(gust.velocity(t, x_le), float)
        shift = np.real(wind) * t if self.gust_in_air_mass else 0.0
        return np.asarray(gust.velocity(t, np.real(x_le) - shift), float)

    def evaluate(self, vloc, a_loc, g_loc, z, controls=None, *, outputs: bool = False):
        """Loads (na, 6) on the strips' nodes (local frames) and the state equations' right sides (na, n_z).

        Inputs may carry leading batch axes (complex-step columns): ``vloc`` (..., na, 6)
        the strips' (V, Omega), ``a_loc``/``g_loc`` (..., na, 3) free stream and gust,
        ``z`` (..., na, n_z). ``controls`` maps flap names to deflections [rad].
        The arithmetic is the compiled kernel :func:`strip_kernel`.
        """
        na, nz = self.na, self.n_z
        delta = self._delta(controls)
        ins = [np.asarray(u) for u in (vloc, a_loc, g_loc, z)]
        complex_ = any(u.dtype.kind == "c" for u in ins) or (delta is not None and delta.dtype.kind == "c")
        dtype = np.dtype(complex if complex_ else float)
        # every strip computed: an input given for one strip stands for all (the outputs have all of them)
        shape = _common_shape([u.shape[:-1] for u in ins])[:-1] + (na,)
        batch = shape[:-1]
        nb = math.prod(batch)
        args = [_batched(u, shape, k, nb, dtype) for u, k in zip(ins, (6, 3, 3, nz))]
        delta = np.zeros(na, dtype) if delta is None else np.ascontiguousarray(delta, dtype=dtype)
        loads = np.empty((nb, na, 6), dtype)
        zdot = np.empty((nb, na, nz), dtype)
        extra = np.empty((nb, na, 5), dtype)
        code, consts = self._model
        strip_kernel(*args, delta, self._geometry, self._polar, self._width, code, self.n_motion, consts,
                      self.rho, loads, zdot, extra)
        loads, zdot = loads.reshape(batch + (na, 6)), zdot.reshape(batch + (na, nz))
        if outputs:
            extra = extra.reshape(batch + (na, 5))
            return loads, zdot, {"alpha": extra[..., 0], "cl": extra[..., 1], "lift_per_length": extra[..., 2],
                                 "ut": extra[..., 3], "weff": extra[..., 4]}
        return loads, zdot

    def evaluate_global(self, frames, v, w, wind, g_glob, controls=None):
        """Quasi-steady loads of strips in a known motion, everything in global axes: ``frames``
        (..., na, 3, 3) of the strips' nodes, their velocities ``v`` and angular velocities ``w``
        (..., na, 3), the air velocity ``wind`` (3,) and the gust ``g_glob`` (..., na, 3) or None.
        Returns (forces, moments about the strip points), (..., na, 3) each: C evaluate(C^T ...)
        (:func:`strip_global_kernel`), for strips without states (quasi-steady)."""
        if self.n_z:
            raise ValueError("evaluate_global is for quasi-steady strips (no aerodynamic states)")
        na = self.na
        delta = self._delta(controls)
        ins = [np.asarray(u) for u in (frames, v, w, wind) + (() if g_glob is None else (g_glob,))]
        complex_ = any(u.dtype.kind == "c" for u in ins) or (delta is not None and delta.dtype.kind == "c")
        dtype = np.dtype(complex if complex_ else float)
        frames = ins[0]
        shape = _common_shape([frames.shape[:-2]] + [u.shape[:-1] for u in ins[1:3]]
                              + ([ins[4].shape[:-1]] if g_glob is not None else []))
        batch = shape[:-1]
        nb = math.prod(batch)
        fr = np.ascontiguousarray(frames, dtype=dtype)
        fr = fr.reshape(nb, na, 3, 3) if fr.shape[:-2] == shape else fr.reshape(-1, na, 3, 3)
        if fr.shape[0] not in (1, nb):
            fr = np.ascontiguousarray(np.broadcast_to(frames, shape + (3, 3)), dtype=dtype).reshape(nb, na, 3, 3)
        vb, wb = _batched(ins[1], shape, 3, nb, dtype), _batched(ins[2], shape, 3, nb, dtype)
        gb = np.zeros((1, na, 3), dtype) if g_glob is None else _batched(ins[4], shape, 3, nb, dtype)
        delta = np.zeros(na, dtype) if delta is None else np.ascontiguousarray(delta, dtype=dtype)
        out = np.empty((nb, na, 6), dtype)
        strip_global_kernel(fr, vb, wb, np.ascontiguousarray(ins[3], dtype=dtype), gb, delta, self._geometry,
                             self._polar, self._width, self.rho, out)
        out = out.reshape(batch + (na, 6))
        return out[..., :3], out[..., 3:]

    def rigid_motion_totals(self, frames, r, v_ref, dv, omega, wind, g_glob, controls=None):
        """Total quasi-steady force and moment about a reference point of strips moving as one rigid body,
        global axes: the strip points at ``r`` (na, 3) from the reference point move at
        (v_ref + omega x r) + dv_b, column b of ``dv`` (nb, 3), and turn at ``omega``; ``frames``
        (na, 3, 3), the air velocity ``wind`` (3,), the gust ``g_glob`` (1 or nb, na, 3) or None.
        Returns (nb, 6): force, then the moment sum of r x f + m (:func:`_rigid_totals_kernel`)."""
        frames, r, v_ref, dv, omega, wind, g, delta = self._rigid_inputs(frames, r, v_ref, dv, omega, wind, g_glob,
                                                                         controls)
        out = np.empty((dv.shape[0], 6), dv.dtype)
        _rigid_totals_kernel(frames, r, v_ref, dv, omega.reshape(1, 3), wind, g, delta, self._geometry, self._polar,
                             self._width, self.rho, out)
        return out

    def rigid_motion_difference(self, frames, r, v_ref, dv, omega, wind, g_glob, controls=None):
        """:meth:`rigid_motion_totals` of the motion (v_ref, omega) in the gust ``g_glob`` (na, 3) (None: no
        gust) minus that of the motion (v_ref + ``dv``, omega) without it, (6,): the two columns in one pass
        (:func:`rigid_difference_kernel`)."""
        frames, r, v_ref, dv, omega, wind, g, delta = self._rigid_inputs(frames, r, v_ref, dv, omega, wind, g_glob,
                                                                         controls)
        out = np.empty(6, dv.dtype)
        rigid_difference_kernel(frames, r, v_ref, dv, omega, wind, g, delta, self._geometry, self._polar,
                                 self._width, self.rho, out)
        return out

    def _rigid_inputs(self, frames, r, v_ref, dv, omega, wind, g_glob, controls):
        """The arguments of the rigid-motion kernels: every array C-contiguous and complex if any input is
        (complex step), else float; the gust (1 or nb, na, 3), zeros if None; the strips' flap deflections."""
        if self.n_z:
            raise ValueError("the rigid-motion totals are for quasi-steady strips (no aerodynamic states)")
        delta = self._delta(controls)
        ins = [np.asarray(u) for u in (frames, r, v_ref, dv, omega, wind) + (() if g_glob is None else (g_glob,))]
        dtype = np.dtype(complex if np.result_type(*ins, *(() if delta is None else (delta,))).kind == "c" else float)
        c = [np.ascontiguousarray(u, dtype=dtype) for u in ins]
        na = self.na
        g = np.zeros((1, na, 3), dtype) if g_glob is None else c[6].reshape(-1, na, 3)
        delta = np.zeros(na, dtype) if delta is None else np.ascontiguousarray(delta, dtype=dtype)
        return c[0], c[1], c[2], c[3].reshape(-1, 3), c[4], c[5], g, delta

    def rigid_motion_jacobian(self, frames, r, v_ref, omega, wind, controls=None, columns=ALL_COLUMNS):
        """d(force; moment)/d(v_ref, omega) (6, 6) of :meth:`rigid_motion_totals` (one column, no velocity
        offset, no gust) at real ``v_ref``, ``omega``, ``wind`` and controls: central differences per
        component of (v_ref, omega) in ``columns`` (the others' columns zero), one batched pass of
        :func:`rigid_jacobian_kernel`."""
        if self.n_z:
            raise ValueError("rigid_motion_jacobian is for quasi-steady strips (no aerodynamic states)")
        out = np.zeros((6, 6))
        rigid_jacobian_kernel(np.ascontiguousarray(frames, dtype=float), np.ascontiguousarray(r, dtype=float),
                               np.asarray(v_ref, float), np.asarray(omega, float), np.asarray(wind, float),
                               self.deflections(controls), self._geometry, self._polar, self._width, self.rho, columns,
                               out)
        return out

    def _delta(self, controls):
        """Flap deflection of every strip (None: no flap deflected), complex if the controls are; the last
        one's array again for the same deflections (callers do not write to it)."""
        cached = self._delta_cached(controls)
        return None if cached is None else cached[1]

    def _delta_cached(self, controls):
        """(key, :meth:`_delta`'s array, its real contiguous copy or None), None if no flap is deflected."""
        if controls and self.flap_names:
            values = tuple([controls.get(name, 0.0) for name in self.flap_names])
            key = (values, any(map(isinstance, values, repeat(complex))))  # (1 + 0j == 1: the dtype apart)
            cached = self.__dict__.get("_delta_cache")
            if cached is None or cached[0] != key:
                delta = np.array(values + (0.0,))[self.flap]
                cached = self._delta_cache = (key, delta, None if key[1] else np.ascontiguousarray(delta, float))
            return cached
        return None

    def deflections(self, controls):
        """:meth:`_delta` as the compiled passes take it: a real array for every strip, zeros with no flap
        deflected (one array each, reused)."""
        cached = self._delta_cached(controls)
        if cached is None:
            zeros = self.__dict__.get("_no_deflection")
            if zeros is None:
                zeros = self._no_deflection = np.zeros(self.na)
            return zeros
        return np.ascontiguousarray(cached[1], float) if cached[2] is None else cached[2]

    def root_load(self, loads):
        """The strip loads (na, 6) acting on the beam's root node (local frame; zero if it has no strip)."""
        k = self.__dict__.get("_root_strip")
        if k is None:
            k = self._root_strip = np.nonzero(self.nodes == self.beam.root)[0]
        return loads[k[0]] if len(k) else np.zeros(6)

    def local_jacobians(self, vloc, a_loc, g_loc, z, controls=None):
        """Derivatives of (loads, zdot) of each strip with respect to its own inputs, by complex step.

        One batched evaluation with a column per input component (strips do not interact):
        returns d/d(V, Omega) (na, 6+nz, 6), d/d a_loc (na, 6+nz, 3), d/d g_loc (na, 6+nz, 3),
        d/dz (na, 6+nz, nz); output rows are the 6 loads then the n_z state equations.
        """
        nz = self.n_z
        ncol = 6 + 3 + 3 + nz
        h = 1e-30
        eye = np.eye(ncol)
        pert = 1j * h * eye  # (ncol, ncol)
        vb = vloc[None] + pert[:, None, :6]
        ab = a_loc[None] + pert[:, None, 6:9]
        gb = g_loc[None] + pert[:, None, 9:12]
        zb = z[None] + pert[:, None, 12:]
        loads, zdot = self.evaluate(vb, ab, gb, zb, controls)
        out = np.concatenate([loads, zdot], axis=-1).imag / h  # (ncol, na, 6+nz)
        d = np.transpose(out, (1, 2, 0))  # (na, 6+nz, ncol)
        return d[..., :6], d[..., 6:9], d[..., 9:12], d[..., 12:]


def _batched(u, shape, k, nb, dtype):
    """``u`` broadcast to ``shape + (k,)`` as a C-contiguous (nb, na, k) array of ``dtype``."""
    full = shape + (k,)
    if u.shape == full:
        if u.dtype == dtype and u.flags.c_contiguous:
            return u.reshape(nb, shape[-1], k)
        return np.ascontiguousarray(u, dtype=dtype).reshape(nb, shape[-1], k)
    out = np.empty(full, dtype)
    out[...] = u
    return out.reshape(nb, shape[-1], k)


def _common_shape(shapes):
    """The broadcast of ``shapes`` (usually all equal, or each a trailing part of the longest)."""
    first = shapes[0]
    if all(sh == first for sh in shapes[1:]):
        return first
    longest = max(shapes, key=len)
    if all(longest[len(longest) - len(sh):] == sh for sh in shapes):
        return longest
    return np.broadcast_shapes(*shapes)


@njit(cache=True)
def strip_kernel(vloc, a_loc, g_loc, z, delta, geom, polar, width, model, n_motion, consts, rho, loads, zdot, extra):
    """The strip loads and state equations of :meth:`StripAero.evaluate`, strip by strip, batch column by
    column. ``geom``/``polar``: :meth:`StripAero._prepare`; ``model`` 0 quasi-steady, 1 Jones/Wagner with
    ``consts`` = (direct, beta_j, A_j beta_j), 2 Peters with ``consts`` = (b, c, Kussner beta_j, A_j beta_j);
    with ``polar[i, 14]`` > 0 the last that many states are Leishman-Beddoes dynamic stall's
    (:func:`flexflight.aero.dynamic_stall.lb_kernel`, constants ``polar[i, 15:29]``), which then gives cl, cd
    and cm (the flap's increments added); else with ``polar[i, 29]`` > 0 the strip's section table
    (:func:`flexflight.aero.polar.table_lookup`, from ``polar[i, 29:]``) gives them, the flap's increments
    added unless the table has a flap axis. Writes ``loads`` (nb, na, 6), ``zdot`` (nb, na, nz) and ``extra``
    (nb, na, 5): alpha, cl, lift per length, u_t, w_eff. Complex inputs (complex step) run through the same arithmetic."""
    nb, na = vloc.shape[0], vloc.shape[1]
    nz = z.shape[2]
    for bi in range(nb):
        for i in range(na):
            g = geom[i]
            v0, v1, v2 = vloc[bi, i, 0], vloc[bi, i, 1], vloc[bi, i, 2]
            w0, w1, w2 = vloc[bi, i, 3], vloc[bi, i, 4], vloc[bi, i, 5]
            a0, a1, a2 = a_loc[bi, i, 0], a_loc[bi, i, 1], a_loc[bi, i, 2]
            q0, q1, q2 = g_loc[bi, i, 0], g_loc[bi, i, 1], g_loc[bi, i, 2]
            d0, d1, d2 = a0 - v0, a1 - v1, a2 - v2
            # air velocity at three-quarter chord, a - V - Omega x r_3/4, and (Omega x r) . e = Omega . (r x e)
            ut = (d0 * g[0] + d1 * g[1] + d2 * g[2]) - (w0 * g[9] + w1 * g[10] + w2 * g[11]) \
                + (q0 * g[0] + q1 * g[1] + q2 * g[2])
            w34 = (d0 * g[3] + d1 * g[4] + d2 * g[5]) - (w0 * g[12] + w1 * g[13] + w2 * g[14])
            wg = q0 * g[3] + q1 * g[4] + q2 * g[5]
            om = w0 * g[6] + w1 * g[7] + w2 * g[8]
            # (Omega x a) . n: the rate of w_3/4 other than the accelerations (those are in E)
            wxa_n = (w1 * a2 - w2 * a1) * g[3] + (w2 * a0 - w0 * a2) * g[4] + (w0 * a1 - w1 * a0) * g[5]
            ut_s = ut if ut.real > U_FLOOR else ut * 0.0 + U_FLOOR
            pl = polar[i]
            ub = ut_s / pl[0]
            n_ds = int(pl[14])
            if model == 0:
                weff = w34 + wg
            elif model == 1:
                acc = ut * 0.0
                for j in range(nz - n_ds):
                    acc += consts[5 + j] * z[bi, i, j]
                    zdot[bi, i, j] = (w34 if j < 2 else wg) - consts[1 + j] * ub * z[bi, i, j]
                weff = consts[0] * w34 + ub * acc
            else:
                nm = n_motion
                acc = ut * 0.0
                for j in range(nm):
                    acc += consts[j] * z[bi, i, j]
                    zdot[bi, i, j] = consts[nm + j] * (-wxa_n) - ub * z[bi, i, j]
                acc_g = ut * 0.0
                for j in range(2):
                    acc_g += consts[2 * nm + 2 + j] * z[bi, i, nm + j]
                    zdot[bi, i, nm + j] = wg - consts[2 * nm + j] * ub * z[bi, i, nm + j]
                weff = w34 - 0.5 * acc + ub * acc_g
            alpha = np.arctan(weff / ut_s)
            if n_ds:
                cl, cd, cm = lb_kernel(alpha, ub, z[bi, i, nz - n_ds:], zdot[bi, i, nz - n_ds:], pl[15:29], pl[3],
                                       pl[5])
                cl = cl + pl[6] * delta[i]
                cm = cm + pl[7] * delta[i]
            elif pl.shape[0] > 29 and pl[29] > 0:
                cl, cd, cm = table_lookup(pl[29:], alpha, np.sqrt(ut * ut + weff * weff), 2.0 * pl[0], rho,
                                          delta[i])
                if pl[31] < 2:
                    cl = cl + pl[6] * delta[i]
                    cm = cm + pl[7] * delta[i]
            else:
                cl = pl[1] + pl[2] * alpha + pl[6] * delta[i]
                cm = pl[5] + pl[7] * delta[i]
                cd = pl[3] + pl[4] * cl * cl
            if pl[9] != 0.0:  # quasi-static blend to the flat plate past the stall angle
                mag = np.sqrt(alpha * alpha + 1e-12)
                sig = 1.0 / (1.0 + np.exp(-(mag - pl[8]) / STALL_BLEND))
                cl = (1 - sig) * cl + sig * np.sin(2 * alpha)
                cd = (1 - sig) * cd + sig * (pl[3] + 2 * np.sin(alpha) ** 2)
            umag = np.sqrt(ut * ut + weff * weff)
            hu = pl[10] * umag
            # lift along (u_t n - w_eff c)/U, drag along (u_t c + w_eff n)/U, at the aerodynamic centre
            cn = hu * (cl * ut + cd * weff)
            cc = hu * (cd * ut - cl * weff)
            # apparent mass, non-acceleration parts: lift -pi rho b^2 (Omega x a) . n at mid-chord, and the
            # moment -pi rho b^3 u_t omega / 2 about it; with the pitching moment along p
            lnc = pl[12] * (-wxa_n)
            cp = pl[11] * umag * umag * cm + pl[13] * ut * om
            for k in range(3):
                loads[bi, i, k] = cn * g[3 + k] + cc * g[k] + lnc * g[3 + k]
                loads[bi, i, 3 + k] = cn * g[15 + k] + cc * g[18 + k] + lnc * g[21 + k] + cp * g[6 + k]
            extra[bi, i, 0] = alpha
            extra[bi, i, 1] = cl
            extra[bi, i, 2] = pl[10] / width[i] * umag * umag * cl  # (1/2) rho c U^2 cl
            extra[bi, i, 3] = ut
            extra[bi, i, 4] = weff


@njit(cache=True)
def strip_global_kernel(frames, v, w, wind, g, delta, geom, polar, width, rho, out):
    """:func:`strip_kernel` (quasi-steady) on velocities given in global axes: the strips' (V, Omega)
    and the air's free stream and gust turned into each strip's frame, C^T u, and the loads turned back,
    C l. ``frames`` (1 or nb, na, 3, 3); ``v``, ``w``, ``g`` (nb, na, 3) (``g`` may have 1 column);
    writes ``out`` (nb, na, 6)."""
    nb, na = v.shape[0], v.shape[1]
    dt = out.dtype
    vloc = np.empty((nb, na, 6), dt)
    a_loc = np.empty((nb, na, 3), dt)
    g_loc = np.empty((nb, na, 3), dt)
    tmp = np.empty((na, 3), dt)
    for b in range(nb):
        fr = frames[0 if frames.shape[0] == 1 else b]
        to_local_kernel(fr, v[b], tmp)
        vloc[b, :, 0:3] = tmp
        to_local_kernel(fr, w[b], tmp)
        vloc[b, :, 3:6] = tmp
        to_local_kernel(fr, wind.reshape(1, 3), a_loc[b])
        to_local_kernel(fr, g[0 if g.shape[0] == 1 else b], g_loc[b])
    loads = np.empty((nb, na, 6), dt)
    strip_kernel(vloc, a_loc, g_loc, np.empty((nb, na, 0), dt), delta, geom, polar, width, 0, 0, np.zeros(0), rho,
                  loads, np.empty((nb, na, 0), dt), np.empty((nb, na, 5), dt))
    for b in range(nb):
        fb = 0 if frames.shape[0] == 1 else b
        for i in range(na):
            for k in range(3):
                out[b, i, k] = (frames[fb, i, k, 0] * loads[b, i, 0] + frames[fb, i, k, 1] * loads[b, i, 1]
                                + frames[fb, i, k, 2] * loads[b, i, 2])
                out[b, i, 3 + k] = (frames[fb, i, k, 0] * loads[b, i, 3] + frames[fb, i, k, 1] * loads[b, i, 4]
                                    + frames[fb, i, k, 2] * loads[b, i, 5])


@njit(cache=True)
def leading_edges_kernel(frames, positions, nodes, r_le, out):
    """out = x + C r_le per strip: the leading edges from the frames (., 3, 3) and positions (., 3) of the
    strips' nodes ``nodes`` (indices into them)."""
    for i in range(out.shape[0]):
        n = nodes[i]
        for k in range(3):
            out[i, k] = positions[n, k] + (frames[n, k, 0] * r_le[i, 0] + frames[n, k, 1] * r_le[i, 1]
                                           + frames[n, k, 2] * r_le[i, 2])


@njit(cache=True)
def to_local_kernel(frames, u, out):
    """out = C^T u per strip: global vectors ``u`` (na or 1, 3) in the strips' frames (na, 3, 3)."""
    one = u.shape[0] == 1
    for i in range(out.shape[0]):
        j = 0 if one else i
        for k in range(3):
            out[i, k] = frames[i, 0, k] * u[j, 0] + frames[i, 1, k] * u[j, 1] + frames[i, 2, k] * u[j, 2]


@njit(cache=True)
def _rigid_totals_kernel(frames, r, v_ref, dv, omega, wind, g, delta, geom, polar, width, rho, out):
    """:meth:`StripAero.rigid_motion_totals`: the strips' velocities (v_ref + omega_b x r) + dv_b, the loads
    (:func:`strip_global_kernel`) and, per column b, their sums: the force, and the moment about the
    reference point, r x f + m. ``omega`` (1 or nb, 3): one angular velocity for every column, or one each."""
    nb, na = dv.shape[0], r.shape[0]
    dt = out.dtype
    v = np.empty((nb, na, 3), dt)
    w = np.empty((nb, na, 3), dt)
    for b in range(nb):
        om = omega[0 if omega.shape[0] == 1 else b]
        for i in range(na):
            v[b, i, 0] = (v_ref[0] + (om[1] * r[i, 2] - om[2] * r[i, 1])) + dv[b, 0]
            v[b, i, 1] = (v_ref[1] + (om[2] * r[i, 0] - om[0] * r[i, 2])) + dv[b, 1]
            v[b, i, 2] = (v_ref[2] + (om[0] * r[i, 1] - om[1] * r[i, 0])) + dv[b, 2]
            for k in range(3):
                w[b, i, k] = om[k]
    loads = np.empty((nb, na, 6), dt)
    strip_global_kernel(frames.reshape(1, na, 3, 3), v, w, wind, g, delta, geom, polar, width, rho, loads)
    for b in range(nb):
        for k in range(6):
            out[b, k] = 0.0
        for i in range(na):
            f0, f1, f2 = loads[b, i, 0], loads[b, i, 1], loads[b, i, 2]
            out[b, 0] += f0
            out[b, 1] += f1
            out[b, 2] += f2
            out[b, 3] += (r[i, 1] * f2 - r[i, 2] * f1) + loads[b, i, 3]
            out[b, 4] += (r[i, 2] * f0 - r[i, 0] * f2) + loads[b, i, 4]
            out[b, 5] += (r[i, 0] * f1 - r[i, 1] * f0) + loads[b, i, 5]


@njit(cache=True)
def rigid_difference_kernel(frames, r, v_ref, dv, omega, wind, g, delta, geom, polar, width, rho, out):
    """:meth:`StripAero.rigid_motion_difference`: :func:`_rigid_totals_kernel` on two columns, the motion with
    the gust ``g`` (1, na, 3) and the motion offset by ``dv`` (1, 3) without it, and ``out`` (6,) the first's
    totals less the second's."""
    na = r.shape[0]
    dt = out.dtype
    cols = np.zeros((2, 3), dt)
    gust = np.zeros((2, na, 3), dt)
    for k in range(3):
        cols[1, k] = dv[0, k]
    for i in range(na):
        for k in range(3):
            gust[0, i, k] = g[0, i, k]
    tot = np.empty((2, 6), dt)
    _rigid_totals_kernel(frames, r, v_ref, cols, omega.reshape(1, 3), wind, gust, delta, geom, polar, width, rho, tot)
    for k in range(6):
        out[k] = tot[0, k] - tot[1, k]


#: the relative step of :func:`rigid_jacobian_kernel`'s central differences
JACOBIAN_STEP = 1e-6


@njit(cache=True)
def rigid_jacobian_kernel(frames, r, v_ref, omega, wind, delta, geom, polar, width, rho, columns, out):
    """:meth:`StripAero.rigid_motion_jacobian`: :func:`_rigid_totals_kernel` on two real columns per component j of
    (v_ref, omega) in ``columns``, the motion with component j stepped by ±h (the velocity's as the offset dv_j, the
    angular velocity's in omega_j), and ``out[:, j]`` their central difference over 2h: the derivative of (force;
    moment) with respect to component j (the other columns of ``out`` untouched). h is JACOBIAN_STEP of the speed
    (at least 1 m/s) for a velocity, and the angular velocity that moves the farthest strip by as much: an error of
    O(h²) from truncation and O(ε/h) ≈ 1e-10 of the loads from round-off. (A complex step would be exact, at the
    price of a complex specialisation of the strips' kernels, seconds of compiling at a first run.)"""
    na, nb = r.shape[0], columns.shape[0]
    speed = np.sqrt(v_ref[0] * v_ref[0] + v_ref[1] * v_ref[1] + v_ref[2] * v_ref[2])
    h_v = JACOBIAN_STEP * max(speed, 1.0)
    reach = 1e-3
    for i in range(na):
        reach = max(reach, np.sqrt(r[i, 0] * r[i, 0] + r[i, 1] * r[i, 1] + r[i, 2] * r[i, 2]))
    h_w = h_v / reach
    dv = np.zeros((2 * nb, 3))
    om = np.empty((2 * nb, 3))
    steps = np.empty(nb)
    for b in range(nb):
        for c in range(2):
            for k in range(3):
                om[2 * b + c, k] = omega[k]
        j = columns[b]
        sign = 1.0
        for c in range(2):
            if j < 3:
                dv[2 * b + c, j] = sign * h_v
            else:
                om[2 * b + c, j - 3] = omega[j - 3] + sign * h_w
            sign = -1.0
        steps[b] = h_v if j < 3 else h_w
    tot = np.empty((2 * nb, 6))
    _rigid_totals_kernel(frames, r, v_ref, dv, om, wind, np.zeros((1, na, 3)), delta, geom, polar, width, rho, tot)
    for b in range(nb):
        for k in range(6):
            out[k, columns[b]] = (tot[2 * b, k] - tot[2 * b + 1, k]) / (2.0 * steps[b])
