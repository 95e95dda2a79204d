"""Second derivatives of the solver's rows: ``sum_r w_r d^2 g_r / dz^2`` in closed form.

The rows' part of the Lagrangian's Hessian ``d^2 f + sum_r w_r d^2 g_r`` (``w`` the
multipliers): what the SQP method's model and the derivatives of the optimum
(`jaxbez.solver._lagrangian.lagrangian_hessian`) add to the cost's Hessian, and
what the augmented Lagrangian's Gauss-Newton model leaves out. For one scenario (no
batch axes), in the scaled variables ``z`` (`Scaling`):

* **kinematic rows** are quadratic forms of the control points
  (`jaxbez.solver._kinematic`): ``g_r = sum_ij F_rij <c_i, c_j> + const``, so
  their weighted curvature is ``length^2 (sum_r w_r (F_r + F_r^T)) (x) I_d`` on the
  free points, per vehicle (`kinematic_curvature`, ``(m, L, L)``, constant in
  ``z``);
* **separation rows** ``1 - |a(s) - b(t)| / E_min`` at the trackers: the curvature of
  the tracked *local minimum* of the distance, the trackers following the curves
  (the implicit function theorem on the closest points' stationarity,
  ``phi_xx - phi_xs phi_ss^-1 phi_sx``, parameters at an end of ``[0, 1]`` held),
  from the exact second derivatives of one row in its 2 (n-3) d + 2 local variables
  (`separation_curvature`). Rows whose closest points touch or are not
  isolated add no curvature (their second derivative is not defined).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier, distance, problem
from jaxbez._numerics import safe_norm
from jaxbez._types import Array
from jaxbez.scenarios import Scenario
from jaxbez.solver._airframe_rows import extra_models
from jaxbez.solver._kinematic import kinematic_model, kinematic_sizes
from jaxbez.solver._scaling import Scaling

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = ["kinematic_curvature", "row_curvature", "separation_curvature"]

# Below this fraction of E_min a pair touches: the distance has no second derivative.
TOUCHING = 1e-6
# A tracker's closest points are isolated when the 2 x 2 Hessian of the squared
# distance in (s, t) has a determinant above this fraction of its scale.
REGULAR = 1e-9


def kinematic_curvature(
    scaling: Scaling, scenario: Scenario, weights: Array, config: SolverConfig
) -> Array:
    """``(m, L, L)``: ``sum_r w_r d^2 g_r / dz_v^2`` per vehicle ``v`` (``L = (n-3) d``).

    Args:
        scaling: the instance's `Scaling`.
        scenario: one scenario.
        weights: ``(m R,)`` one weight per kinematic row, vehicle-major (the order
            of `jaxbez.solver.kinematic.kinematic_rows`).
        config: ``mode``, ``bound_depth``, ``num_samples`` are read.
    """
    model = kinematic_model(scenario, config)
    n, dim = scenario.degree, scenario.dim
    num_vehicles = scenario.num_vehicles
    sizes = kinematic_sizes(n, config)
    weights = weights.reshape(num_vehicles, -1)
    w_min, w_max, w_acc, w_air = jnp.split(weights[:, : sum(sizes)], np.cumsum(sizes)[:-1], axis=1)
    speed = model.speed_forms + np.swapaxes(model.speed_forms, 1, 2)
    accel = model.accel_forms + np.swapaxes(model.accel_forms, 1, 2)
    free = slice(2, n - 1)
    form = (
        jnp.einsum(
            "vq,qij->vij", model.min_weight * w_min + model.max_weight * w_max, speed[:, free, free]
        )
        + jnp.einsum("vq,qij->vij", model.accel_weight * w_acc, accel[:, free, free])
        + jax.vmap(jnp.diag)(2.0 * w_air / model.radius2)
    )  # (v, n-3, n-3)
    eye = jnp.eye(dim, dtype=form.dtype)
    blocks = form[:, :, None, :, None] * eye[None, None, :, None, :]
    start = sum(sizes)  # the airframe rows and the zones' follow the first four blocks
    for extra in extra_models(scenario, config):
        stop = start + extra.constant.shape[-1]
        blocks = blocks + extra.curvature(weights[:, start:stop], free)
        start = stop
    blocks = scaling.length**2 * blocks
    local = (n - 3) * dim
    return blocks.reshape(num_vehicles, local, local)


def _basis(n: int, s: Array) -> tuple[Array, Array, Array]:
    """The Bernstein basis of degree ``n`` at ``s`` and its two derivatives, ``(n+1,)`` each."""

    def lower(basis):  # d/ds of degree-k Bernstein polynomials, from degree k - 1
        k = basis.shape[-1]
        return k * (jnp.pad(basis, (1, 0)) - jnp.pad(basis, (0, 1)))

    first = lower(bezier.bernstein(n - 1, s)) if n >= 1 else jnp.zeros(n + 1)
    second = lower(lower(bezier.bernstein(n - 2, s))) if n >= 2 else jnp.zeros(n + 1)
    return bezier.bernstein(n, s), first, second


def _row_hessian(a: Array, b: Array, params: Array, min_separation: Array):
    """One separation row's second derivatives in its local variables, in closed form.

    The row is ``phi = -|a(s) - b(t)| / E_min`` (plus constants); ``a``, ``b``
    ``(n+1, d)`` control points (m), ``params = (s, t)``. With ``diff = a(s) - b(t)``,
    ``u = diff / |diff|``, ``P = (I - u u^T) / |diff|``, ``D = d diff / dx`` and
    ``T = d diff / d(s, t) = [a'(s), -b'(t)]``:
    ``phi_xx = -D^T P D / E``, ``phi_ss = -(T^T P T + diag(u.a''(s), -u.b''(t))) / E``,
    ``phi_xs[:, j] = -((dD/d sigma_j)^T u + D^T P T_j) / E``.

    Returns ``(H_xx (2F, 2F), H_xs (2F, 2), H_ss (2, 2), dist)`` with ``F = (n-3) d``
    the free coordinates of ``a`` then ``b``, in metres.
    """
    n, dim = a.shape[0] - 1, a.shape[1]
    free = slice(2, n - 1)
    basis_a, first_a, second_a = _basis(n, params[0])
    basis_b, first_b, second_b = _basis(n, params[1])
    diff = basis_a @ a - basis_b @ b
    dist = safe_norm(diff)
    unit = diff / jnp.maximum(dist, 1e-300)
    eye = jnp.eye(dim, dtype=a.dtype)
    projector = (eye - jnp.outer(unit, unit)) / jnp.maximum(dist, 1e-300)
    coefficients = jnp.concatenate([basis_a[free], -basis_b[free]])  # (2(n-3),)
    tangents = jnp.stack([first_a @ a, -(first_b @ b)], -1)  # (d, 2)
    curvatures = jnp.stack([unit @ (second_a @ a), -(unit @ (second_b @ b))])
    # x is ordered (free point f, coordinate k): D = coefficients (x) I_d.
    h_xx = jnp.einsum("f,g,kl->fkgl", coefficients, coefficients, projector)
    h_ss = tangents.T @ projector @ tangents + jnp.diag(curvatures)
    zeros = jnp.zeros(n - 3, a.dtype)
    moving = jnp.stack(
        [jnp.concatenate([first_a[free], zeros]), jnp.concatenate([zeros, -first_b[free]])], -1
    )  # (2(n-3), 2): d(coefficients)/d(s, t)
    h_xs = moving[:, None, :] * unit[None, :, None] + jnp.einsum(
        "f,kl,lj->fkj", coefficients, projector, tangents
    )
    size = 2 * (n - 3) * dim
    scale = -1.0 / min_separation
    return (scale * h_xx.reshape(size, size), scale * h_xs.reshape(size, 2), scale * h_ss, dist)


def separation_curvature(
    z: Array, scaling: Scaling, scenario: Scenario, trackers: Array, weights: Array, pairs=None
) -> Array:
    """``(N, N)``: ``sum_r w_r d^2 g_r / dz^2`` over the ``P K`` tracked separation rows.

    Args:
        z: ``(N,)`` the point.
        scaling: the instance's `Scaling`.
        scenario: one scenario (at least two vehicles).
        trackers: ``(P, K, 2)`` the rows' closest-point parameters.
        weights: ``(P K,)`` one weight per separation row.
        pairs: ``(S, 2)`` the two vehicles of each of the trackers' pair slots
            (`jaxbez.solver._slots`), or ``None``: every pair in order.
    """
    num_vehicles, n, dim = scenario.num_vehicles, scenario.degree, scenario.dim
    if pairs is None:
        pairs = np.stack(distance.pair_indices(num_vehicles), -1)  # (P, 2)
    pair_i, pair_j = pairs[:, 0], pairs[:, 1]
    ctrl = problem.control_points(scaling.free(z), scenario)
    num_pairs, num_trackers = trackers.shape[:2]
    a = jnp.repeat(ctrl[pair_i], num_trackers, axis=0)
    b = jnp.repeat(ctrl[pair_j], num_trackers, axis=0)
    h_xx, h_xs, h_ss, dist = jax.vmap(_row_hessian, in_axes=(0, 0, 0, None))(
        a, b, trackers.reshape(-1, 2), scenario.min_separation
    )
    reduce = _temporal_reduction if scenario.separation == "temporal" else _spatial_reduction
    curvature, regular = reduce(h_xx, h_xs, h_ss, trackers.reshape(-1, 2))
    usable = regular & (dist > TOUCHING * scenario.min_separation)
    weighted = jnp.where(usable, weights, 0.0)[:, None, None] * curvature
    # Each pair's rows summed, then its four (F, F) blocks added on vehicles i and j.
    local = (n - 3) * dim
    per_pair = weighted.reshape(num_pairs, num_trackers, 2, local, 2, local).sum(1)
    full = jnp.zeros((num_vehicles, local, num_vehicles, local), z.dtype)
    full = full.at[pairs[:, :, None], :, pairs[:, None, :], :].add(
        per_pair.transpose(0, 1, 3, 2, 4)  # (P, 2, 2, F, F): block (row vehicle, column vehicle)
    )
    return scaling.length**2 * full.reshape(num_vehicles * local, num_vehicles * local)


def _spatial_reduction(h_xx, h_xs, h_ss, params):
    """``(R, 2F, 2F)`` curvatures and ``(R,)`` regular flags of rows whose closest points
    ``params (R, 2)`` follow the curves in ``(s, t)``.

    The row is a maximum over ``(s, t)`` of ``-|a(s) - b(t)| / E_min``: its curvature
    is ``H_xx - H_xs H_ss^-1 H_sx`` over the interior parameters (a parameter at 0 or 1
    stays there).
    """
    interior = (params > 0.0) & (params < 1.0)
    h_xs = jnp.where(interior[:, None, :], h_xs, 0.0)
    h_ss = jnp.where(interior[:, :, None] & interior[:, None, :], h_ss, -jnp.eye(2))
    det = h_ss[:, 0, 0] * h_ss[:, 1, 1] - h_ss[:, 0, 1] * h_ss[:, 1, 0]
    size = jnp.abs(h_ss[:, 0, 0] * h_ss[:, 1, 1]) + h_ss[:, 0, 1] ** 2 + 1e-300
    regular = det > REGULAR * size
    adjugate = (
        jnp.stack(
            [
                jnp.stack([h_ss[:, 1, 1], -h_ss[:, 0, 1]], -1),
                jnp.stack([-h_ss[:, 1, 0], h_ss[:, 0, 0]], -1),
            ],
            -2,
        )
        / jnp.where(regular, det, 1.0)[:, None, None]
    )
    return h_xx - jnp.einsum("rxi,rij,ryj->rxy", h_xs, adjugate, h_xs), regular


def _temporal_reduction(h_xx, h_xs, h_ss, params):
    """`_spatial_reduction` for rows at one instant: ``s = t = u`` moves as one parameter.

    The row is a maximum over ``u`` of ``-|a(u) - b(u)| / E_min``, so ``H_xu = H_xs 1``,
    ``H_uu = 1^T H_ss 1`` and the curvature is ``H_xx - H_xu H_ux / H_uu`` where ``u``
    is interior and ``H_uu`` clearly negative (an isolated closest approach).
    """
    u = params[:, 0]
    interior = (u > 0.0) & (u < 1.0)
    h_xu = h_xs.sum(-1)
    h_uu = h_ss.sum((-2, -1))
    scale = jnp.abs(h_ss).sum((-2, -1)) + 1e-300
    regular = ~interior | (h_uu < -REGULAR * scale)
    inverse = jnp.where(interior & regular, 1.0 / jnp.where(h_uu < 0.0, h_uu, -1.0), 0.0)
    return h_xx - inverse[:, None, None] * h_xu[:, :, None] * h_xu[:, None, :], regular


def row_curvature(
    z: Array,
    scaling: Scaling,
    scenario: Scenario,
    trackers: Array,
    weights: Array,
    config: SolverConfig,
    pairs=None,
) -> Array:
    """``(N, N)``: ``sum_r w_r d^2 g_r / dz^2`` over all rows (kinematic, separation).

    ``weights (G,)`` in the order of `jaxbez.solver.rows.tracked_rows`; ``pairs`` as
    `separation_curvature`'s.
    """
    num_vehicles = scenario.num_vehicles
    kinematic_count = weights.shape[0] - trackers.shape[0] * trackers.shape[1]
    blocks = kinematic_curvature(scaling, scenario, weights[:kinematic_count], config)
    local = blocks.shape[-1]
    eye = jnp.eye(num_vehicles, dtype=blocks.dtype)
    out = (eye[:, None, :, None] * blocks[:, :, None, :]).reshape(
        num_vehicles * local, num_vehicles * local
    )
    if num_vehicles < 2:
        return out
    return out + separation_curvature(
        z, scaling, scenario, trackers, weights[kinematic_count:], pairs
    )
