"""Figures. matplotlib is imported inside each function, never at package import.

Every function draws into a given ``matplotlib.axes.Axes`` (or makes one) and
returns it, so figures compose; none of them shows a window. The path figures take
one path ``(n+1, d)`` or the paths of one scenario ``(m, n+1, d)``, a colour and a
label (one, or one per path), and say what shape they expected when given another
(``docs/plotting.md``).

Paths (``_paths``): :func:`plot_curve`, :func:`plot_speed_bounds`,
:func:`plot_profiles`, :func:`plot_paths_3d`, :func:`plot_control_points`. The paper's
experiment (``_experiment``): :func:`plot_iterations`, :func:`plot_causes`,
:func:`plot_success_rates`, :func:`plot_clearance`.
"""

from jaxbez.plotting._experiment import (
    plot_causes,
    plot_clearance,
    plot_iterations,
    plot_success_rates,
)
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
    "plot_iterations",
    "plot_paths_3d",
    "plot_profiles",
    "plot_speed_bounds",
    "plot_success_rates",
]
