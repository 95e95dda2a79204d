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
- [`fly`][jaxbez.dynamics.fly]: every vehicle of a solved batch flown along its plan
  through its own gusts, ``draws`` times, returning a [`Flight`][jaxbez.dynamics.Flight]
  (tracking errors, the flown distance of every pair, the share of draws that kept
  ``E_min``); [`fly_path`][jaxbez.dynamics.fly_path], one vehicle in pure JAX
  (differentiable) under an [`Autopilot`][jaxbez.dynamics.Autopilot];
  [`separation_frame`][jaxbez.dynamics.separation_frame] and
  [`flight_frame`][jaxbez.dynamics.flight_frame], the results as tables.

The private modules: ``_inverse`` (the model), ``_planned`` (solved batches, tables) and
``_wind`` (turbulence), ``_autopilot`` (the tracking law and the point mass it commands),
``_closed_loop`` (a batch of flights integrated as one system), ``_separation``
(distances between flown paths), ``_flight`` (the batched Monte Carlo) and ``_tables``
(its tables).
"""

from jaxbez.dynamics._autopilot import Autopilot
from jaxbez.dynamics._closed_loop import Trajectory, fly_path
from jaxbez.dynamics._flight import Flight, fly
from jaxbez.dynamics._inverse import (
    AEROSONDE,
    GRAVITY,
    Airframe,
    FlightState,
    along_paths,
    point_mass,
)
from jaxbez.dynamics._planned import TRAJECTORY_COLUMNS, planned_flight, trajectory_frame
from jaxbez.dynamics._tables import (
    FLIGHT_COLUMNS,
    SEPARATION_COLUMNS,
    flight_frame,
    separation_frame,
)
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
    "SEPARATION_COLUMNS",
    "TRAJECTORY_COLUMNS",
    "Airframe",
    "Autopilot",
    "DrydenScales",
    "Flight",
    "FlightState",
    "Trajectory",
    "along_paths",
    "dryden_scales",
    "flight_frame",
    "fly",
    "fly_path",
    "gust_correlation",
    "planned_flight",
    "point_mass",
    "separation_frame",
    "trajectory_frame",
    "turbulence",
]
