"""Distance between Bézier curves: certified, differentiable, and the paper's.

Three tools for the path-to-path separation ``min over (s, t) |a(s) - b(t)|``:

* [`min_distance`][jaxbez.distance.min_distance] -- a **certified** enclosure ``lower <= true
  minimum <= upper`` by branch and bound on subdivided control polygons. Use it to check paths.
* `separation` -- a **differentiable** estimate from a fixed-depth subdivision
  (the closest pair of control-polygon segments), with the error bound
  [`separation_margin`][jaxbez.distance.separation_margin]: ``separation - margin <= true minimum <=
  separation + margin``. Use it inside an optimiser: ``separation - margin >= E_min`` implies the
  continuous constraint.
* [`certified_separation`][jaxbez.distance.certified_separation] and
  [`pruned_certified_separation`][jaxbez.distance.pruned_certified_separation] -- a **differentiable
  certified lower bound** (each segment pair charged only the deviation of its own pieces); the
  pruned version examines only the closest piece pairs exactly, which makes fine depths affordable.
* [`local_min_distance`][jaxbez.distance.local_min_distance] -- a cheap **differentiable upper
  bound**: the closest pair of a sample grid refined by projected Newton steps on ``(s, t)``; exact
  when the grid lands in the global minimum's basin. The solver's in-loop separation.
* [`paper_min_distance`][jaxbez.distance.paper_min_distance] -- the paper's procedure (Section
  III-B), kept for comparison: neither exact nor a bound.

And a broad phase for fleets:

* [`pair_lower_bounds`][jaxbez.distance.pair_lower_bounds] -- a cheap **certified lower
  bound** of every pair's distance (spatial or at one instant) from boxes of subdivided
  pieces, no search: a pair at least ``E_min`` away by it needs no fine test.

And one tool for the closest approach *at the same instant*, ``min over s |a(s) - b(s)|``
of two paths of one duration (the temporal separation, never below the spatial one):

* [`closest_approach`][jaxbez.distance.closest_approach] -- a **certified** enclosure from the
  Bernstein coefficients of ``|a(s) - b(s)|^2``.

Shapes: curves ``a (..., n+1, d)`` and ``b (..., m+1, d)`` (degrees may differ, batch
axes broadcast); distances in the unit of the control points (metres for paths).
The algorithms and their bounds are written up in ``docs/distance.md``.

The package's modules, from the bottom: `segments` (segment
geometry), `pairs` (vehicle pairs), `culling` (the broad phase),
`branch_and_bound`, `separation`,
`tracking` (local minima and the solver's trackers),
`paper_procedure` and `temporal` (the closest approach at the same instant). The
names below are re-exported from them.
"""

from jaxbez.distance.branch_and_bound import DistanceResult, min_distance, pairwise_min_distance
from jaxbez.distance.culling import pair_lower_bounds
from jaxbez.distance.pairs import pair_indices
from jaxbez.distance.paper_procedure import paper_min_distance
from jaxbez.distance.separation import (
    certified_separation,
    pairwise_certified_separation,
    pairwise_separation,
    polygon_deviation,
    pruned_certified_separation,
    separation,
    separation_margin,
)
from jaxbez.distance.temporal import ApproachResult, closest_approach, pairwise_closest_approach
from jaxbez.distance.tracking import local_min_distance

__all__ = [
    "ApproachResult",
    "DistanceResult",
    "certified_separation",
    "closest_approach",
    "local_min_distance",
    "min_distance",
    "pair_indices",
    "pair_lower_bounds",
    "pairwise_certified_separation",
    "pairwise_closest_approach",
    "pairwise_min_distance",
    "pairwise_separation",
    "paper_min_distance",
    "polygon_deviation",
    "pruned_certified_separation",
    "separation",
    "separation_margin",
]
