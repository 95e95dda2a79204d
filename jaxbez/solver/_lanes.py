"""The lane pool's bookkeeping on the host: `Lanes`.

``L`` lanes hold instances (scenario x start) of a solve. Between segments of the
compiled loop (`jaxbez.solver._pool`) the host packs the lanes that still run
into the first groups, restarts the lanes a repair sends round again, refills the
free lanes with pending instances, and harvests the lanes that finished. Moving a lane
changes nothing in its arithmetic (the group code does not depend on the lane's
position). Everything here is numpy: nothing is compiled.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import numpy as np

from jaxbez._chunks import take
from jaxbez.scenarios import Scenario
from jaxbez.solver._solution import RUNNING

__all__ = ["COUNTS", "Lanes", "Packed"]

COUNTS = ("outer", "steps", "evaluations")
"""The `Lane` counts a restarted lane continues from."""


class Packed(NamedTuple):
    """What `Lanes.pack` did.

    Attributes:
        fresh: ``(L,)`` bool, lanes to start on their (new or restarted) instance.
        occupied: lanes holding an instance, all before the idle ones.
        new: instances taken from the pending ones.
    """

    fresh: np.ndarray
    occupied: int
    new: int


class Lanes:
    """The instance on each lane, its state, start point and scenario (host arrays).

    Args:
        state: the lanes' `State` (numpy leaves, leading
            axis ``L``; idle lanes are not ``RUNNING``).
        x0: ``(L, m, n-3, d)`` the lanes' start points.
        scenario: ``(L,)`` the lanes' scenarios.
    """

    def __init__(self, state, x0: np.ndarray, scenario: Scenario):
        self.state, self.x0, self.scenario = state, x0, scenario
        self.item = np.full(x0.shape[0], -1)  # the instance on each lane; -1: idle
        self.again = np.zeros(x0.shape[0], bool)  # lanes to restart at the next pack

    @property
    def count(self) -> int:
        """``L``."""
        return self.item.shape[0]

    def pack(self, starts: np.ndarray, scenarios: Scenario, pending: int) -> Packed:
        """Running lanes first, then the restarted ones, then pending instances.

        Args:
            starts: ``(S, m, n-3, d)`` every instance's start point.
            scenarios: ``(S,)`` every instance's scenario.
            pending: the first instance not yet given a lane (they are taken in order).

        Returns:
            `Packed`. A restarted lane keeps its counts (`COUNTS`); its
            start is ``starts[item]`` (which `restart` updated).
        """
        lanes, total = self.count, starts.shape[0]
        running = np.flatnonzero((self.item >= 0) & ~self.again)
        restarted = np.flatnonzero(self.again)
        kept = np.concatenate([running, restarted])
        order = np.concatenate([kept, np.setdiff1d(np.arange(lanes), kept)])
        new = np.arange(pending, min(total, pending + lanes - len(kept)))
        occupied = len(kept) + len(new)
        counts = {name: np.asarray(getattr(self.state.lane, name))[restarted] for name in COUNTS}
        self.state = take(self.state, order)
        idle = lanes - occupied
        self.item = np.concatenate([self.item[kept], new, np.full(idle, -1)])
        fresh = np.zeros(lanes, bool)
        fresh[len(running) : occupied] = True
        self.x0 = self.x0[order]
        self.x0[fresh] = starts[self.item[fresh]]
        self.scenario = jax.tree.map(
            lambda lane, full: np.concatenate([lane[kept], full[new], lane[:idle]]),
            self.scenario,
            scenarios,
        )
        self.again = np.zeros(lanes, bool)
        self._counts = (np.arange(len(running), len(kept)), counts)
        return Packed(fresh, occupied, len(new))

    def carry_counts(self) -> None:
        """The restarted lanes (now started afresh) continue from their counts."""
        positions, counts = self._counts
        if not len(positions):
            return
        changes = {}
        for name in COUNTS:
            field = np.array(getattr(self.state.lane, name))
            field[positions] += counts[name].astype(field.dtype)
            changes[name] = field
        self.state = self.state._replace(lane=self.state.lane._replace(**changes))

    def finished(self) -> np.ndarray:
        """``(L,)`` bool: lanes whose instance has stopped (not ``RUNNING``)."""
        return (np.asarray(self.state.lane.status) != RUNNING) & (self.item >= 0)

    def restart(self, lanes: np.ndarray, starts: np.ndarray, length_scale: float) -> None:
        """Sends the ``lanes`` (bool) round again from their current points.

        Their instances' entries of ``starts`` become the points the lanes stopped at
        (in metres: the lane's start plus ``length_scale`` times its scaled ``z``), and
        the next `pack` starts them there with fresh trackers and multipliers.
        """
        items = self.item[lanes]
        z = np.asarray(self.state.lane.z)[lanes].reshape(starts[items].shape)
        starts[items] = self.x0[lanes] + length_scale * z
        self.again |= lanes

    def harvest(self, done: np.ndarray):
        """``(items, states)`` of the ``done`` lanes (bool), which become idle."""
        items = self.item[done]
        states = [np.asarray(leaf)[done] for leaf in jax.tree.leaves(self.state)]
        self.item[done] = -1
        return items, states
