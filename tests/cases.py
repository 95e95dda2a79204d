"""Small scenarios with known answers, shared by the solver tests."""

from jaxbez.scenarios import Scenario

# The paper's limits and airspace, for one scenario (batch shape (1,)).
PAPER_LIMITS = dict(
    min_speed=[10.0],
    max_speed=[40.0],
    max_accel=[0.8],
    min_separation=[60.0],
    centre=[[0.0, 0.0, 0.0]],
    radius=[8000.0],
)


def single_vehicle():
    return Scenario(
        start=[[[0.0, 0.0, 0.0]]],
        start_velocity=[[[20.0, 0.0, 0.0]]],
        final=[[[6000.0, 1500.0, 50.0]]],
        final_velocity=[[[16.0, 12.0, 0.0]]],
        duration=[400.0],
        **PAPER_LIMITS,
    )


def crossing_pair():
    """Two vehicles swapping sides through the origin: mirror images under (y, z) -> -(y, z)."""
    return Scenario(
        start=[[[-3000.0, -150.0, 0.0], [-3000.0, 150.0, 0.0]]],
        start_velocity=[[[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]]],
        final=[[[3000.0, 150.0, 0.0], [3000.0, -150.0, 0.0]]],
        final_velocity=[[[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]]],
        duration=[300.0],
        **PAPER_LIMITS,
    )


def trail_on_one_line(separation="temporal"):
    """Two vehicles on one straight line, the second 150 m behind the first, at 20 m/s:
    their paths coincide (no spatial separation is possible), while at every instant
    they are 150 m apart on the uniform straight lines, the energy's optimum."""
    return Scenario(
        start=[[[-3000.0, 0.0, 0.0], [-3150.0, 0.0, 0.0]]],
        start_velocity=[[[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]]],
        final=[[[3000.0, 0.0, 0.0], [2850.0, 0.0, 0.0]]],
        final_velocity=[[[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]]],
        duration=[300.0],
        **PAPER_LIMITS,
        separation=separation,
    )
