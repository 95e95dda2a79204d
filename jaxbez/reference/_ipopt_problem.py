"""The IPOPT reference's problem in CasADi: exact quadratics and separation rows.

The energy and every kinematic row of `jaxbez.solver.rows` are exact quadratics
of the scaled free points ``z (N,)`` (``|P'|^2``, ``|P''|^2`` and ``|x - centre|^2``
are quadratic forms): their values, gradients and Hessians at ``z = 0``
(`exact_quadratics`, by JAX) define them exactly. They enter one parametric
CasADi problem (`problem_expressions`) as parameters (`parameters`),
so that IPOPT's problem is built once per shape, not per scenario. Each vehicle pair has ``slots``
separation rows, each anchored at a pair of curve parameters (`make_anchor`) and following the
pair's local minimum from there (`_separation_row`).
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import distance, scenarios
from jaxbez.scenarios import Scenario
from jaxbez.solver import SolverConfig
from jaxbez.solver import rows as solver_rows

__all__ = [
    "exact_quadratics",
    "geometry",
    "make_anchor",
    "parameters",
    "problem_expressions",
    "vehicle_quadratics",
]


def _casadi():
    try:
        import casadi
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ImportError(
            "solve_ipopt needs CasADi (with its bundled IPOPT): pip install 'jaxbez[ipopt]'."
        ) from error
    return casadi


@functools.partial(jax.jit, static_argnums=2)
def exact_quadratics(x0, scenario, config):
    """The scaled cost and the kinematic rows as exact quadratics of ``z``.

    Returns:
        ``(c0 (), g (N,), H (N, N), k0 (R,), K1 (R, N), K2 (R, N, N))``: values,
        gradients and Hessians at ``z = 0``.
    """
    scale = solver_rows.scaling(x0, scenario, config)
    zero = jnp.zeros(x0.size)

    def cost(z):
        return solver_rows.cost(z, scale, scenario, config)

    def kinematic(z):
        return solver_rows.cold_kinematic_rows(z, scale, scenario, config)

    return (
        cost(zero),
        jax.grad(cost)(zero),
        jax.hessian(cost)(zero),
        kinematic(zero),
        jax.jacfwd(kinematic)(zero),
        jax.hessian(kinematic)(zero),
    )


# The Newton shift of a separation row's parameters is bounded smoothly by this.
MAX_SHIFT = 0.05


def _curve(ca, ctrl, s):
    """A Bezier curve's point and first two derivatives at a symbolic ``s``.

    Args:
        ca: the casadi module. ctrl: ``n+1`` control points (``(d, 1)`` each).
        s: a scalar expression.
    """
    n = len(ctrl) - 1

    def bernstein(points, s):
        k = len(points) - 1
        return sum(math.comb(k, i) * s**i * (1 - s) ** (k - i) * p for i, p in enumerate(points))

    first = [n * (ctrl[i + 1] - ctrl[i]) for i in range(n)]
    second = [(n - 1) * (first[i + 1] - first[i]) for i in range(n - 1)]
    return bernstein(ctrl, s), bernstein(first, s), bernstein(second, s)


def _separation_row(ca, a, b, anchor, bound, temporal=False):
    """One separation row at an anchored pair of parameters that follows the minimum.

    The row is ``(1 + margin)^2 - |a(s1) - b(t1)|^2`` (units of ``E_min^2``) at the
    parameters ``(s1, t1)`` one Newton step on ``|a(s) - b(t)|^2`` from the anchor
    ``(s0, t0)``, the step bounded smoothly by `MAX_SHIFT`: as the curves move
    the row follows the pair's local minimum (to second order in the shift), where
    a row at fixed parameters lags behind it (an exchange loop on fixed points
    converged only linearly). The row stays the
    distance between two curve points, so it is never more demanding than the pair's
    true minimum. A parameter at an end of its curve (a boundary minimum) is held
    there. For temporal separation the anchor is one instant ``s0 = t0`` and the
    Newton step is on ``|a(u) - b(u)|^2``, so that ``s1 = t1`` too.

    Args:
        anchor: ``(s0, t0, s_free, t_free, active)``; an inactive slot is the row
            ``-1``.
    """
    s0, t0, s_free, t_free, active = (anchor[k] for k in range(5))
    pa, da, dda = _curve(ca, a, s0)
    pb, db, ddb = _curve(ca, b, t0)
    diff = pa - pb
    gs, gt = 2 * ca.dot(diff, da), -2 * ca.dot(diff, db)
    hss = 2 * (ca.dot(da, da) + ca.dot(diff, dda))
    htt = 2 * (ca.dot(db, db) - ca.dot(diff, ddb))
    hst = -2 * ca.dot(da, db)
    if temporal:  # one parameter u = s = t, held at an end
        gu = s_free * (gs + gt)
        huu = s_free * (hss + htt + 2 * hst) + (1 - s_free)
        huu = ca.fmax(huu, 1e-12 * ca.fabs(hss + htt) + 1e-30)
        step_s = step_t = -gu / huu
    else:
        # The free parameters only: a held one gets the unit curvature and no slope.
        gs, gt, hst = s_free * gs, t_free * gt, s_free * t_free * hst
        hss, htt = s_free * hss + (1 - s_free), t_free * htt + (1 - t_free)
        det = ca.fmax(hss * htt - hst**2, 1e-12 * (hss**2 + htt**2) + 1e-30)
        step_s, step_t = -(htt * gs - hst * gt) / det, -(hss * gt - hst * gs) / det
    shrink = MAX_SHIFT / ca.sqrt(MAX_SHIFT**2 + step_s**2 + step_t**2)
    point_a = _curve(ca, a, s0 + shrink * step_s)[0]
    point_b = _curve(ca, b, t0 + shrink * step_t)[0]
    gap = point_a - point_b
    return active * (bound - ca.dot(gap, gap)) - (1 - active)


def problem_expressions(
    vehicles: int, degree: int, dim: int, num_rows: int, slots: int, temporal: bool = False
):
    """The parametric CasADi problem for these sizes: ``{"x", "p", "f", "g"}`` (SX).

    Variables ``z (m F,)``, vehicle-major (``F = (n-3) d`` per vehicle). Parameters:
    the quadratics of `vehicle_quadratics` (each kinematic row is a quadratic
    of its own vehicle's ``F`` variables), the fixed control points and the origin
    of the free ones (units of ``E_min``), metres per unit of ``z`` over ``E_min``,
    ``(1 + margin)^2`` and every pair's ``slots`` anchors (`_separation_row`).
    Constraints ``g(z) <= 0``: ``R`` kinematic rows per vehicle, then ``slots``
    separation rows per pair (at one instant with ``temporal``).
    """
    ca = _casadi()
    f, r = (degree - 3) * dim, num_rows
    size = vehicles * f
    z = ca.SX.sym("z", size)
    c0, g, hess = ca.SX.sym("c0"), ca.SX.sym("g", size), ca.SX.sym("H", size, size)
    params, rows = [c0, g, ca.vec(hess)], []
    for v in range(vehicles):
        zv = z[v * f : (v + 1) * f]
        k0, k1, k2 = (
            ca.SX.sym(f"k0_{v}", r),
            ca.SX.sym(f"K1_{v}", r, f),
            ca.SX.sym(f"K2_{v}", r, f * f),
        )
        rows.append(k0 + ca.mtimes(k1, zv) + 0.5 * ca.mtimes(k2, ca.vec(ca.mtimes(zv, zv.T))))
        params += [k0, ca.vec(k1), ca.vec(k2)]
    fixed = ca.SX.sym("fixed", dim, 4 * vehicles)  # column 4 v + k: P0, P1, P(n-1), Pn
    origin = ca.SX.sym("origin", dim, (degree - 3) * vehicles)
    length, bound = ca.SX.sym("length"), ca.SX.sym("r2")
    pair_i, pair_j = distance.pair_indices(vehicles)
    anchors = ca.SX.sym("anchors", 5, slots * len(pair_i))
    params += [ca.vec(fixed), ca.vec(origin), length, bound, ca.vec(anchors)]
    ctrl = []
    for v in range(vehicles):
        inner = [
            origin[:, v * (degree - 3) + k] + length * z[v * f + k * dim : v * f + (k + 1) * dim]
            for k in range(degree - 3)
        ]
        ends = [fixed[:, 4 * v + k] for k in range(4)]
        ctrl.append([ends[0], ends[1], *inner, ends[2], ends[3]])
    for p, (i, j) in enumerate(zip(pair_i, pair_j, strict=True)):
        for k in range(slots):
            anchor = anchors[:, p * slots + k]
            rows.append(_separation_row(ca, ctrl[i], ctrl[j], anchor, bound, temporal))
    cost = c0 + ca.dot(g, z) + 0.5 * ca.dot(z, ca.mtimes(hess, z))
    return {"x": z, "p": ca.vertcat(*params), "f": cost, "g": ca.vertcat(*rows)}


def vehicle_quadratics(quadratics, scenario: Scenario, config: SolverConfig):
    """`exact_quadratics`' rows regrouped per vehicle, on that vehicle's variables.

    Returns:
        ``(c0, g, H, k0 (m, R), K1 (m, R, F), K2 (m, R, F, F))`` with ``F`` the
        variables of one vehicle, rows vehicle-major.
    """
    c0, g, hess, k0, k1, k2 = (np.asarray(q) for q in quadratics)
    vehicles = scenario.num_vehicles
    order = np.argsort(
        solver_rows.kinematic_order(
            vehicles, scenario.degree, config, scenario.limits, scenario.num_zones
        )
    )
    f = g.size // vehicles
    blocks = np.arange(vehicles * f).reshape(vehicles, f)
    rows = order.reshape(vehicles, -1)  # (m, R) block-order indices of each vehicle's rows
    k1v = np.stack([k1[rows[v]][:, blocks[v]] for v in range(vehicles)])
    k2v = np.stack([k2[rows[v]][:, blocks[v]][:, :, blocks[v]] for v in range(vehicles)])
    return c0, g, hess, k0[rows], k1v, k2v


def parameters(quadratics, geometry, anchors: np.ndarray, margin: float) -> np.ndarray:
    """The parameter vector of `problem_expressions` (CasADi's ``vec`` is column-major).

    Args:
        quadratics: `vehicle_quadratics`.
        geometry: ``(fixed (m, 4, d), origin (m, n-3, d), length)`` in units of
            ``E_min``.
        anchors: ``(P, slots, 5)``, see `_separation_row`.
        margin: ``config.constraint_margin``.
    """
    c0, g, hess, k0, k1, k2 = quadratics
    fixed, origin, length = geometry
    flat = [np.atleast_1d(c0), g, hess.ravel("F")]
    for v in range(len(k0)):
        flat += [k0[v], k1[v].ravel("F"), k2[v].reshape(len(k0[v]), -1).ravel("F")]
    flat += [
        fixed.reshape(-1, fixed.shape[-1]).T.ravel("F"),
        origin.reshape(-1, origin.shape[-1]).T.ravel("F"),
        np.array([length, (1.0 + margin) ** 2]),
        anchors.reshape(-1, 5).T.ravel("F"),
    ]
    return np.concatenate(flat)


def geometry(x0: np.ndarray, scenario: Scenario, config: SolverConfig):
    """``(fixed (m, 4, d), origin (m, n-3, d), length)``: the curves' data over ``E_min``."""
    scale = solver_rows.scaling(x0, scenario, config)
    e_min = float(scenario.min_separation)
    fixed = np.asarray(scenarios.fixed_control_points(scenario)) / e_min
    return fixed, np.asarray(scale.origin) / e_min, scale.length / e_min


def make_anchor(s: float, t: float) -> np.ndarray:
    """An active anchor at ``(s, t)``; a parameter at an end of its curve is held."""
    end = 1e-9
    return np.array([s, t, end < s < 1 - end, end < t < 1 - end, 1.0], float)
