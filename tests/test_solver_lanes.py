"""Tests of jaxbez.solver._lanes alone: packing, refill, restart and harvest of the pool's
lanes, on a hand-made state (numpy, nothing compiled)."""

from typing import NamedTuple

import numpy as np

from jaxbez.solver._core import Lane, State
from jaxbez.solver._lanes import Lanes
from jaxbez.solver._solution import RUNNING

LANES, INSTANCES = 4, 7


class Own(NamedTuple):
    penalty: np.ndarray


def idle_state(lanes=LANES):
    """A zero state (every lane idle: status 0, not RUNNING)."""
    zeros = np.zeros(lanes)
    lane = Lane(
        z=np.zeros((lanes, 2)),
        multipliers=np.zeros((lanes, 3)),
        stationarity=zeros.copy(),
        status=np.zeros(lanes, int),
        outer=np.zeros(lanes, int),
        steps=np.zeros(lanes, int),
        evaluations=np.zeros(lanes, int),
        trackers=np.zeros((lanes, 1, 1, 2)),
        pairs=np.zeros((lanes, 1, 2), np.int32),
    )
    return State(lane, Own(zeros.copy()))


def starts_and_scenarios():
    starts = np.arange(INSTANCES * 2, dtype=float).reshape(INSTANCES, 1, 1, 2)
    return starts, {"id": np.arange(INSTANCES)}  # any pytree with a leading axis


def started(lanes: Lanes, fresh: np.ndarray) -> None:
    """What the start kernel does to the fresh lanes: a running lane at zero counts, its
    z and penalty marking the instance it holds."""
    lane = lanes.state.lane
    item = lanes.item.astype(float)
    status = np.where(fresh, RUNNING, lane.status)
    z = np.where(fresh[:, None], item[:, None], lane.z)
    counts = {n: np.where(fresh, 0, getattr(lane, n)) for n in ("outer", "steps", "evaluations")}
    lane = lane._replace(status=status, z=z, **counts)
    lanes.state = State(lane, Own(np.where(fresh, 10 * item, lanes.state.own.penalty)))


def step(lanes: Lanes, stop: dict) -> None:
    """A segment: every running lane counts steps; the lanes in ``stop`` (lane: status)
    stop there."""
    lane = lanes.state.lane
    running = lane.status == RUNNING
    status = lane.status.copy()
    for index, code in stop.items():
        status[index] = code
    lanes.state = lanes.state._replace(
        lane=lane._replace(
            status=status,
            steps=lane.steps + 5 * running,
            evaluations=lane.evaluations + 50 * running,
            outer=lane.outer + running,
        )
    )


def test_the_first_pack_fills_every_lane_in_order():
    starts, scen = starts_and_scenarios()
    state = idle_state()
    lanes = Lanes(state, np.zeros((LANES, 1, 1, 2)), {"id": np.zeros(LANES, int)})
    assert not lanes.finished().any()  # idle lanes are not finished instances
    packed = lanes.pack(starts, scen, pending=0)
    assert (packed.occupied, packed.new) == (LANES, LANES)
    np.testing.assert_array_equal(packed.fresh, True)
    np.testing.assert_array_equal(lanes.item, np.arange(LANES))
    np.testing.assert_array_equal(lanes.x0, starts[:LANES])
    np.testing.assert_array_equal(lanes.scenario["id"], np.arange(LANES))


def test_finished_lanes_are_harvested_and_refilled_behind_the_running_ones():
    starts, scen = starts_and_scenarios()
    lanes = Lanes(idle_state(), np.zeros((LANES, 1, 1, 2)), {"id": np.zeros(LANES, int)})
    packed = lanes.pack(starts, scen, 0)
    started(lanes, packed.fresh)
    step(lanes, {1: 0, 3: 2})  # instances 1 and 3 stop (CONVERGED, MAX_ITERATIONS)
    done = lanes.finished()
    np.testing.assert_array_equal(done, [False, True, False, True])
    items, states = lanes.harvest(done)
    np.testing.assert_array_equal(items, [1, 3])
    status_leaf = states[3]  # the leaves in tree order: z, multipliers, stationarity, status
    np.testing.assert_array_equal(status_leaf, [0, 2])
    np.testing.assert_array_equal(states[0][:, 0], [1.0, 3.0])  # their z marks the instance
    np.testing.assert_array_equal(lanes.item, [0, -1, 2, -1])

    packed = lanes.pack(starts, scen, pending=LANES)
    assert (packed.occupied, packed.new) == (4, 2)
    # The running instances 0 and 2 first, with their state moved along; then 4 and 5.
    np.testing.assert_array_equal(lanes.item, [0, 2, 4, 5])
    np.testing.assert_array_equal(packed.fresh, [False, False, True, True])
    np.testing.assert_array_equal(lanes.state.lane.z[:2, 0], [0.0, 2.0])
    np.testing.assert_array_equal(lanes.state.own.penalty[:2], [0.0, 20.0])
    np.testing.assert_array_equal(lanes.state.lane.steps[:2], [5, 5])
    np.testing.assert_array_equal(lanes.x0[2:], starts[4:6])
    np.testing.assert_array_equal(lanes.scenario["id"], [0, 2, 4, 5])


def test_a_restarted_lane_starts_at_its_point_and_keeps_its_counts():
    starts, scen = starts_and_scenarios()
    lanes = Lanes(idle_state(), np.zeros((LANES, 1, 1, 2)), {"id": np.zeros(LANES, int)})
    started(lanes, lanes.pack(starts, scen, 0).fresh)
    step(lanes, {0: 0, 2: 0})  # instances 0 and 2 stop CONVERGED
    again = np.array([False, False, True, False])  # a repair sends instance 2 round again
    start_before = lanes.x0[2].copy()
    z = lanes.state.lane.z[2].copy()
    lanes.restart(again, starts, length_scale=1000.0)
    np.testing.assert_array_equal(starts[2], start_before + 1000.0 * z.reshape(starts[2].shape))
    done = lanes.finished() & ~again
    items, _ = lanes.harvest(done)
    np.testing.assert_array_equal(items, [0])

    packed = lanes.pack(starts, scen, pending=LANES)
    # Running (1, 3), then the restarted 2, then the next pending instance 4.
    np.testing.assert_array_equal(lanes.item, [1, 3, 2, 4])
    np.testing.assert_array_equal(packed.fresh, [False, False, True, True])
    assert (packed.occupied, packed.new) == (4, 1)
    np.testing.assert_array_equal(lanes.x0[2], starts[2])  # its new start
    started(lanes, packed.fresh)  # the start kernel zeroes the counts ...
    lanes.carry_counts()  # ... and the restarted lane continues from its own
    np.testing.assert_array_equal(lanes.state.lane.steps, [5, 5, 5, 0])
    np.testing.assert_array_equal(lanes.state.lane.evaluations, [50, 50, 50, 0])
    np.testing.assert_array_equal(lanes.state.lane.outer, [1, 1, 1, 0])


def test_the_pool_empties_once_every_instance_is_harvested():
    starts, scen = starts_and_scenarios()
    lanes = Lanes(idle_state(), np.zeros((LANES, 1, 1, 2)), {"id": np.zeros(LANES, int)})
    pending, seen = 0, []
    for _ in range(10):
        packed = lanes.pack(starts, scen, pending)
        pending += packed.new
        if not packed.occupied:
            break
        started(lanes, packed.fresh)
        # Every segment the first running lane stops.
        first = int(np.flatnonzero(lanes.state.lane.status == RUNNING)[0])
        step(lanes, {first: 0})
        items, _ = lanes.harvest(lanes.finished())
        seen += list(items)
    assert sorted(seen) == list(range(INSTANCES)) and pending == INSTANCES
    assert packed.occupied == 0
    np.testing.assert_array_equal(lanes.item, -1)
