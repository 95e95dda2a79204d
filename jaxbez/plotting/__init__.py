"""Figures. matplotlib is imported inside each function, never at package import.

Every function draws into a given ``matplotlib.axes.Axes`` (or makes one) and
returns it, so figures compose; none of them shows a window. The path figures take
one path ``(n+1, d)`` or the paths of one scenario ``(m, n+1, d)``, a colour and a
label (one, or one per path), and say what shape they expected when given another
(``docs/plotting.md``).

Paths (``_paths``): [`plot_curve`][jaxbez.plotting.plot_curve],
[`plot_speed_bounds`][jaxbez.plotting.plot_speed_bounds],
[`plot_profiles`][jaxbez.plotting.plot_profiles], [`plot_paths_3d`][jaxbez.plotting.plot_paths_3d],
[`plot_control_points`][jaxbez.plotting.plot_control_points]. The paper's experiment
(``_experiment``): [`plot_iterations`][jaxbez.plotting.plot_iterations],
[`plot_causes`][jaxbez.plotting.plot_causes],
[`plot_success_rates`][jaxbez.plotting.plot_success_rates],
[`plot_clearance`][jaxbez.plotting.plot_clearance]. Flights (``_flights``):
[`plot_flights`][jaxbez.plotting.plot_flights],
[`plot_flown_separation`][jaxbez.plotting.plot_flown_separation]. Fleets (``_fleets``), for
tens to a hundred vehicles: [`plot_fleet`][jaxbez.plotting.plot_fleet],
[`plot_pair_distances`][jaxbez.plotting.plot_pair_distances],
[`plot_profile_bands`][jaxbez.plotting.plot_profile_bands].
"""

from jaxbez.plotting._experiment import (
    plot_causes,
    plot_clearance,
    plot_iterations,
    plot_success_rates,
)
from jaxbez.plotting._fleets import plot_fleet, plot_pair_distances, plot_profile_bands
from jaxbez.plotting._flights import plot_flights, plot_flown_separation
from jaxbez.plotting._paths import (
    plot_control_points,
    plot_curve,
    plot_paths_3d,
    plot_profiles,
    plot_speed_bounds,
)

__all__ = [
    "plot_causes",
    "plot_clearance",
    "plot_control_points",
    "plot_curve",
    "plot_fleet",
    "plot_flights",
    "plot_flown_separation",
    "plot_iterations",
    "plot_pair_distances",
    "plot_paths_3d",
    "plot_profile_bands",
    "plot_profiles",
    "plot_speed_bounds",
    "plot_success_rates",
]
