"""Dynamics: what it takes an airframe to fly the planned paths.

Inverse dynamics of a fixed-wing point mass in coordinated flight (``docs/dynamics.md``
has the model, the derivation and its checks): along a path's velocity and
acceleration, in still air or a steady wind, the airspeed, flight-path angle, heading,
course, turn rate, bank angle, load factor, lift coefficient and the specific thrust
the path needs.

- [`point_mass`][jaxbez.dynamics.point_mass]: from velocities and accelerations, any
  batch shape; [`along_paths`][jaxbez.dynamics.along_paths]: along Bézier control
  points at fractions of their duration. Both are pure JAX (jit, vmap, grad).
- [`planned_flight`][jaxbez.dynamics.planned_flight]: per scenario and vehicle of a
  solved batch; [`trajectory_frame`][jaxbez.dynamics.trajectory_frame]: the
  trajectories sampled at a chosen rate as a table (CSV, Parquet).
- [`Airframe`][jaxbez.dynamics.Airframe] (a pytree of its parameters) and
  [`AEROSONDE`][jaxbez.dynamics.AEROSONDE], the default.
- [`turbulence`][jaxbez.dynamics.turbulence]: Dryden gusts (MIL-F-8785C, low altitude)
  drawn from a key; [`dryden_scales`][jaxbez.dynamics.dryden_scales] and
  [`gust_correlation`][jaxbez.dynamics.gust_correlation], the model's scales and
  autocorrelations.

The private modules: ``_inverse`` (the model), ``_planned`` (solved batches, tables) and
``_wind`` (turbulence), ``_flight`` (the closed loop) and ``_tables`` (the flown table).
"""

from jaxbez.dynamics._flight import Autopilot, Flight, fly, fly_path
from jaxbez.dynamics._inverse import (
    AEROSONDE,
    GRAVITY,
    Airframe,
    FlightState,
    along_paths,
    point_mass,
)
from jaxbez.dynamics._planned import TRAJECTORY_COLUMNS, planned_flight, trajectory_frame
from jaxbez.dynamics._tables import FLIGHT_COLUMNS, flight_frame
from jaxbez.dynamics._wind import (
    INTENSITIES,
    DrydenScales,
    dryden_scales,
    gust_correlation,
    turbulence,
)

__all__ = [
    "AEROSONDE",
    "FLIGHT_COLUMNS",
    "GRAVITY",
    "INTENSITIES",
    "TRAJECTORY_COLUMNS",
    "Airframe",
    "Autopilot",
    "DrydenScales",
    "Flight",
    "FlightState",
    "along_paths",
    "dryden_scales",
    "flight_frame",
    "fly",
    "fly_path",
    "gust_correlation",
    "planned_flight",
    "point_mass",
    "trajectory_frame",
    "turbulence",
]
