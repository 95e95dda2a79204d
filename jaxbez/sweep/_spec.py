"""What a sweep is: [`SweepSpec`][jaxbez.sweep.SweepSpec], its cells, seeds and TOML form."""

from __future__ import annotations

import dataclasses
import itertools
import math
import pathlib
import tomllib

import numpy as np

from jaxbez import scenarios
from jaxbez.solver import SolverConfig
from jaxbez.sweep import _toml

__all__ = ["SweepSpec", "default_chunk_size", "load_spec"]

SEED_POLICIES = ("common", "independent")
SAMPLINGS = ("lhs", "random")
# Parameters that change array shapes (one compiled solve per value): not axes.
_STRUCTURAL = ("num_vehicles", "degree", "row_size", "separation")
# SolverConfig fields that do not change results (left out of the spec's identity).
_NOT_RESULTS = ("progress",)
# What only a preset sweep has (a sweep over a saved batch leaves them at their defaults).
_PRESET_ONLY = ("grid", "ranges", "num_points", "overrides", "per_cell")


def _is_int(value) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _refuse_structural(axis: str) -> None:
    if axis in _STRUCTURAL:
        raise ValueError(
            f"axis {axis}: it changes the compiled solve (array shapes or the kind of "
            "separation), so it cannot be swept; run one sweep per value (overrides)."
        )


def _number(axis: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"axis {axis}: value {value!r} is not a number.")
    return float(value)


# Axes that are angles in degrees: two values a multiple of 360 apart are one cell.
_HEADING_AXES = ("start_heading", "final_heading")


def default_chunk_size(total: int) -> int:
    """Scenarios per chunk when a spec gives none: about ``total / 8``, rounded up to a
    multiple of 256 (the solver's lanes) and kept in ``[256, 4096]``.

    Eight chunks or more let a stopped sweep keep most of its work and move its
    progress bar on Dask; 4096 bounds the memory of one ``solve``.
    """
    return int(min(4096, max(256, 256 * -(-total // (8 * 256)))))


@dataclasses.dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """A sweep: scenarios from a preset over a set of parameter cells (keyword-only).

    The cells are the Cartesian product of the ``grid`` axes, times the points of a
    design over ``ranges`` (a Latin hypercube or uniform random points, ``num_points``
    of them). Each cell holds ``per_cell`` scenarios drawn by
    ``scenarios.generate(cell_seed, per_cell, preset, **overrides, **cell)``.

    Seed policy (``seeds``): ``"common"`` (default) draws every cell with ``seed``:
    common random numbers, the cells' scenarios have the same start points, random
    headings and lead positions and differ only by the swept parameters, so that
    differences between cells are the parameters' effect and not sampling noise.
    ``"independent"`` gives cell ``c`` the seed ``SeedSequence(seed, spawn_key=(c,))``
    ([`cell_seed`][jaxbez.sweep.SweepSpec.cell_seed]): independent samples per cell.

    Attributes:
        preset: a name in `jaxbez.scenarios.PRESETS`.
        grid: axis name -> values (a preset parameter, e.g. ``final_heading`` in
            degrees or ``max_accel`` in m/s^2).
        ranges: axis name -> ``(low, high)`` for the design over ranges.
        sampling: ``"lhs"`` (Latin hypercube, scipy) or ``"random"`` (uniform).
        num_points: points of the design over ``ranges``.
        per_cell: scenarios per cell.
        seed: the scenarios' seed, an int in ``[0, 2**63)``.
        seeds: the seed policy, ``"common"`` or ``"independent"``.
        overrides: preset parameters fixed for the whole sweep.
        solver: the [`SolverConfig`][jaxbez.SolverConfig] of every chunk.
        chunk_size: scenarios per chunk (one ``solve`` call, one file written, the
            unit of resume and of progress on Dask); it bounds the memory of a run.
            ``None`` (the default): about an eighth of the sweep, a multiple of 256
            between 256 and 4096 ([`default_chunk_size`][jaxbez.sweep.default_chunk_size]).
        scenarios: instead of a preset's cells, the path of a batch written by
            [`jaxbez.scenarios.save`][] (``.npz``): the sweep solves that batch, in
            chunks, resumable and distributable like any other (one cell, no axes;
            ``per_cell`` is the batch's size). The file must not change while the
            sweep's directory is in use: its SHA-256 is in ``sweep.toml``.
        sensitivities: add the derivative columns: ``derivative_status`` (the
            [`Derivative`][jaxbez.Derivative] name) and ``dcost_d_<field>`` for every
            scalar scenario field (``duration``, ``min_speed``, ``max_speed``,
            ``max_accel``, ``min_separation``, ``radius``), by
            [`jaxbez.sensitivity`][] at the chunk's solution (NaN where the code is
            ``NOT_A_SUCCESS`` or ``NOT_CONVERGED``; ``docs/differentiation.md``).
        store_paths: also write every scenario's control points to
            ``DIR/paths.parquet`` (one row per scenario, keyed by ``chunk``, ``cell``,
            ``index``; [`read_paths`][jaxbez.sweep.read_paths]).
    """

    preset: str = "paper"
    grid: dict = dataclasses.field(default_factory=dict)
    ranges: dict = dataclasses.field(default_factory=dict)
    sampling: str = "lhs"
    num_points: int = 0
    per_cell: int = 256
    seed: int = 0
    seeds: str = "common"
    overrides: dict = dataclasses.field(default_factory=dict)
    solver: SolverConfig = dataclasses.field(default_factory=SolverConfig)
    chunk_size: int | None = None
    scenarios: str | None = None
    sensitivities: bool = False
    store_paths: bool = False

    def __post_init__(self):
        for name in ("sensitivities", "store_paths"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise ValueError(f"{name} must be True or False; got {getattr(self, name)!r}.")
        if self.scenarios is not None:
            self._check_batch_file()
        for name, least in (("per_cell", 1), ("chunk_size", 1), ("num_points", 0)):
            value = getattr(self, name)
            if name == "chunk_size" and value is None:
                continue
            if not _is_int(value) or value < least:
                raise ValueError(f"{name} must be an int >= {least}; got {value!r}.")
        if not _is_int(self.seed) or not 0 <= self.seed < 2**63:
            raise ValueError(f"seed must be an int in [0, 2**63); got {self.seed!r}.")
        if self.seeds not in SEED_POLICIES:
            raise ValueError(f"seeds must be one of {SEED_POLICIES}; got {self.seeds!r}.")
        if self.sampling not in SAMPLINGS:
            raise ValueError(f"sampling must be one of {SAMPLINGS}; got {self.sampling!r}.")
        if not isinstance(self.solver, SolverConfig):
            raise TypeError(f"solver must be a SolverConfig; got {type(self.solver).__name__}.")
        if self.preset not in scenarios.PRESETS:
            raise ValueError(
                f"unknown preset {self.preset!r}; choose from {sorted(scenarios.PRESETS)}."
            )
        object.__setattr__(self, "overrides", self._checked_overrides())
        object.__setattr__(self, "grid", self._checked_grid())
        object.__setattr__(self, "ranges", self._checked_ranges())
        if self.ranges and self.num_points < 1:
            raise ValueError("ranges need num_points >= 1 (the design's points).")
        if self.num_points and not self.ranges:
            raise ValueError("num_points needs ranges to place its points in.")
        if self.chunk_size is None:
            object.__setattr__(self, "chunk_size", default_chunk_size(self.total))

    def _check_batch_file(self) -> None:
        """A sweep over a saved batch: no preset axes; ``per_cell`` is the batch size."""
        path = pathlib.Path(self.scenarios)
        if not path.is_file():
            raise ValueError(f"scenarios: {path} is not a file (write one with scenarios.save).")
        defaults = {f.name: f.default for f in dataclasses.fields(self) if f.name in _PRESET_ONLY}
        given = [
            name
            for name in _PRESET_ONLY
            if getattr(self, name) not in (defaults[name], {}, [], None) and name != "per_cell"
        ]
        if given:
            raise ValueError(
                f"a sweep over a saved batch (scenarios={self.scenarios!r}) has no preset "
                f"cells; drop {given}."
            )
        size = batch_size(path)
        if self.per_cell not in (256, size):  # the default, or the batch's own size
            raise ValueError(f"per_cell must be the batch's size {size}; got {self.per_cell}.")
        object.__setattr__(self, "scenarios", str(path.resolve()))
        object.__setattr__(self, "per_cell", size)

    # -- validation ------------------------------------------------------------------
    def _check_value(self, axis: str, value, base: dict) -> None:
        """A value of an axis as ``generate`` would take it, or a ValueError naming both."""
        try:
            scenarios.parameters(self.preset, 1, **{**base, axis: value})
        except ValueError as error:
            raise ValueError(f"axis {axis}, value {value!r}: {error}") from None

    def _checked_overrides(self) -> dict:
        overrides = dict(self.overrides)
        try:
            scenarios.parameters(self.preset, 1, **overrides)
        except ValueError as error:
            raise ValueError(f"overrides: {error}") from None
        return overrides

    def _checked_grid(self) -> dict:
        grid = {}
        for axis, values in dict(self.grid).items():
            _refuse_structural(axis)
            if axis in self.overrides:
                raise ValueError(f"axis {axis} is also an override; keep one.")
            values = [values] if np.ndim(values) == 0 else list(values)
            if not values:
                raise ValueError(f"axis {axis} is empty: give it at least one value.")
            values = [_number(axis, v) for v in values]
            if len(set(values)) != len(values):
                raise ValueError(f"axis {axis} repeats a value: {values}.")
            if axis in _HEADING_AXES:  # degrees: 400 is the heading 40
                turns = [v % 360.0 for v in values]
                if len(set(turns)) != len(turns):
                    raise ValueError(
                        f"axis {axis} repeats a heading: {values} degrees are {turns} modulo 360."
                    )
            for value in values:
                self._check_value(axis, value, self.overrides)
            grid[axis] = values
        return grid

    def _checked_ranges(self) -> dict:
        ranges = {}
        for axis, bounds in dict(self.ranges).items():
            _refuse_structural(axis)
            if axis in self.overrides or axis in self.grid:
                raise ValueError(f"axis {axis} is given twice (range and grid or override).")
            if np.ndim(bounds) != 1 or len(bounds) != 2:
                raise ValueError(f"axis {axis}: a range is (low, high); got {bounds!r}.")
            low, high = (_number(axis, v) for v in bounds)
            if not low < high:
                raise ValueError(f"axis {axis}: the range needs low < high; got {bounds!r}.")
            for value in (low, high):
                self._check_value(axis, value, self.overrides)
            ranges[axis] = [low, high]
        return ranges

    # -- cells -----------------------------------------------------------------------
    @property
    def axes(self) -> list[str]:
        """The swept parameters: grid axes, then range axes."""
        return [*self.grid, *self.ranges]

    def cells(self) -> list[dict[str, float]]:
        """Every cell's parameters, in order (cell ``c`` is entry ``c``); a sweep over a
        saved batch has one cell, with no parameters."""
        grid = [
            dict(zip(self.grid, values, strict=True))
            for values in itertools.product(*self.grid.values())
        ]
        if not self.ranges:
            return grid
        lows = np.array([low for low, _ in self.ranges.values()])
        highs = np.array([high for _, high in self.ranges.values()])
        if self.sampling == "lhs":
            from scipy.stats import qmc

            unit = qmc.LatinHypercube(d=len(lows), seed=self.seed).random(self.num_points)
        else:
            unit = np.random.default_rng(self.seed).random((self.num_points, len(lows)))
        points = [
            dict(zip(self.ranges, map(float, lows + u * (highs - lows)), strict=True)) for u in unit
        ]
        return [{**g, **p} for g in grid for p in points]

    @property
    def num_cells(self) -> int:
        """Number of cells."""
        return math.prod(len(v) for v in self.grid.values()) * (self.num_points or 1)

    @property
    def total(self) -> int:
        """Scenarios in the sweep."""
        return self.num_cells * self.per_cell

    @property
    def num_chunks(self) -> int:
        """Chunks of ``chunk_size`` scenarios (the last may be shorter)."""
        return -(-self.total // self.chunk_size)

    def cell_seed(self, cell: int) -> int:
        """The ``generate`` seed of cell ``cell`` under the seed policy."""
        if self.seeds == "common":
            return self.seed
        state = np.random.SeedSequence(self.seed, spawn_key=(cell,)).generate_state(1, np.uint64)
        return int(state[0] >> np.uint64(1))

    # -- TOML ------------------------------------------------------------------------
    def to_document(self) -> dict:
        """The resolved spec as a TOML-ready dict (every solver field written out)."""
        solver = {k: v for k, v in self.solver.to_document().items() if k not in _NOT_RESULTS}
        return dict(
            preset=self.preset,
            per_cell=self.per_cell,
            seed=self.seed,
            seeds=self.seeds,
            chunk_size=self.chunk_size,
            sampling=self.sampling,
            num_points=self.num_points,
            grid=dict(self.grid),
            ranges=dict(self.ranges),
            overrides=dict(self.overrides),
            solver=solver,
            sensitivities=bool(self.sensitivities),
            store_paths=bool(self.store_paths),
            **(
                {}
                if self.scenarios is None
                else dict(scenarios=self.scenarios, scenarios_sha256=_sha256(self.scenarios))
            ),
        )

    def to_toml(self) -> str:
        """The resolved spec as TOML text (``DIR/sweep.toml``)."""
        return "# jaxbez sweep: the resolved spec of this directory\n" + _toml.dumps(
            self.to_document()
        )

    @classmethod
    def from_document(cls, document: dict) -> SweepSpec:
        """A spec from a dict of the [`to_document`][jaxbez.sweep.SweepSpec.to_document] form
        (missing keys: defaults)."""
        document = dict(document)
        digest = document.pop("scenarios_sha256", None)
        if digest is not None and document.get("scenarios") is not None:
            path = document["scenarios"]
            if pathlib.Path(path).is_file() and _sha256(path) != digest:
                raise ValueError(
                    f"scenarios: {path} has changed since the sweep was written (its SHA-256 "
                    "differs): the results would mix two batches."
                )
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(document) - known)
        if unknown:
            raise ValueError(f"unknown sweep spec key(s) {unknown}; known: {sorted(known)}.")
        solver = SolverConfig.from_document(document.pop("solver", {}))
        return cls(**document, solver=solver)

    def differences(self, other: SweepSpec) -> list[str]:
        """``'key: this -> other'`` for every entry of the resolved specs that differs."""
        mine, theirs = _flat(self.to_document()), _flat(other.to_document())
        keys = sorted(set(mine) | set(theirs))
        return [
            f"{key}: {mine.get(key, '(absent)')!r} -> {theirs.get(key, '(absent)')!r}"
            for key in keys
            if mine.get(key) != theirs.get(key)
        ]


def batch_size(path) -> int:
    """The number of scenarios in a batch file of `jaxbez.scenarios.save`."""
    with np.load(pathlib.Path(path)) as data:
        if "duration" not in data:
            raise ValueError(f"scenarios: {path} is not a file of scenarios.save.")
        return int(np.shape(data["duration"])[0])


def _sha256(path) -> str:
    import hashlib

    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


def _flat(document: dict, prefix: str = "") -> dict:
    """Nested tables as dotted keys (``solver.method.qp_iterations``)."""
    out = {}
    for key, value in document.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def load_spec(path) -> SweepSpec:
    """A [`SweepSpec`][jaxbez.sweep.SweepSpec] from a TOML file (the format of
    ``DIR/sweep.toml``)."""
    with pathlib.Path(path).open("rb") as file:
        return SweepSpec.from_document(tomllib.load(file))
