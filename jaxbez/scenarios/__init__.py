"""Scenarios: boundary conditions, limits and airspace of multi-UAV path problems.

A [`Scenario`][jaxbez.scenarios.Scenario] holds a batch of problems (batch shape ``(...)``, usually
``(B,)``) of ``m`` vehicles in ``d`` dimensions, in SI units (``shared/DESIGN.md``):

=====================  ================  ==========================================
field                  shape             meaning
=====================  ================  ==========================================
``start``              ``(..., m, d)``   start positions ``p0`` (m)
``start_velocity``     ``(..., m, d)``   start velocities ``v0`` (m/s)
``final``              ``(..., m, d)``   final positions ``pf`` (m)
``final_velocity``     ``(..., m, d)``   final velocities ``vf`` (m/s)
``duration``           ``(...)``         common flight time ``T`` (s)
``min_speed``          ``(...)``         ``f_min`` (m/s)
``max_speed``          ``(...)``         ``f_max`` (m/s)
``max_accel``          ``(...)``         ``s_max`` (m/s^2)
``min_separation``     ``(...)``         ``E_min`` (m)
``centre``             ``(..., d)``      airspace sphere centre (m)
``radius``             ``(...)``         airspace sphere radius (m)
``degree``             static int        Bézier degree ``n`` (>= 4)
``separation``         static str        ``"spatial"`` (the paper's: the paths stay
                                         ``E_min`` apart) or ``"temporal"`` (the
                                         vehicles stay ``E_min`` apart at every
                                         instant)
``max_climb_angle``    ``(...)``, opt.   climb and dive angle limit (rad, in
                                         ``(0, pi/2)``)
``max_turn_rate``      ``(...)``, opt.   horizontal turn-rate limit (rad/s, ``> 0``)
``max_load_factor``    ``(...)``, opt.   load-factor limit (``> 1``; 1 in level
                                         flight)
``zone_centre``        ``(..., Z, 3)``,  no-fly zones: a sphere's centre, or a point
                       opt.              on a vertical cylinder's axis (m)
``zone_radius``        ``(..., Z)``      their radii (m; NaN: no zone, padding)
``zone_floor``,        ``(..., Z)``      a cylinder's floor and ceiling (m; -inf,
``zone_ceiling``                         +inf: none); NaN and NaN: a sphere
=====================  ================  ==========================================

The three airframe limits (``LIMIT_FIELDS``, ``docs/problem.md``) are optional:
``None`` (the default) leaves the limit out of the problem and of the pytree's leaves
(``Scenario.limits`` names those present; 3-D scenarios only, ``z`` up); NaN in a
scenario means no limit there, so that batches with and without a limit join. The
four zone fields (``ZONE_FIELDS``) are optional together: ``Z`` zones per scenario,
padded with NaN radii so that scenarios with different numbers of zones batch
(``Scenario.num_zones`` is ``Z``).

Building a ``Scenario`` validates it on the host (``ValueError`` naming the field and
the scenario index). JAX transformations rebuild scenarios without validation, so a
``Scenario`` can be passed through ``jit`` and ``vmap`` like any pytree.

[`generate`][jaxbez.scenarios.generate] draws random scenarios from a preset (``PRESETS``;
[`parameters`][jaxbez.scenarios.parameters] checks its overrides), deterministically for a seed on
every machine; [`concatenate`][jaxbez.scenarios.concatenate] joins batches;
[`save`][jaxbez.scenarios.save] and [`load`][jaxbez.scenarios.load] keep batches in ``.npz`` files
([`to_arrays`][jaxbez.scenarios.to_arrays] and [`from_arrays`][jaxbez.scenarios.from_arrays] are the
one field-to-key map).

The package's private modules: ``_scenario`` (the pytree), ``_fields`` (its fields and
fixed control points), ``_validation``, ``_draws`` (the samplers' random draws),
``_fleets`` (the fleet presets' samplers), ``_presets`` and ``_files``; the names below
are the API.
"""

from jaxbez.scenarios._fields import fixed_control_points
from jaxbez.scenarios._files import (
    FIELDS,
    LIMIT_FIELDS,
    ZONE_FIELDS,
    from_arrays,
    load,
    save,
    to_arrays,
)
from jaxbez.scenarios._presets import PRESETS, generate, parameters
from jaxbez.scenarios._scenario import Scenario, check_batch, concatenate, concatenate_fields
from jaxbez.scenarios._validation import is_valid, validate

__all__ = [
    "FIELDS",
    "LIMIT_FIELDS",
    "PRESETS",
    "ZONE_FIELDS",
    "Scenario",
    "check_batch",
    "concatenate",
    "concatenate_fields",
    "fixed_control_points",
    "from_arrays",
    "generate",
    "is_valid",
    "load",
    "parameters",
    "save",
    "to_arrays",
    "validate",
]
