"""The solver's options: [`SolverConfig`][jaxbez.solver.SolverConfig], and the methods it can
run."""

from __future__ import annotations

import dataclasses
import warnings

from jaxbez.solver._al import AugmentedLagrangian
from jaxbez.solver._core import Method
from jaxbez.solver._gauss_newton import GaussNewton
from jaxbez.solver._legacy import INNER, REMOVED, legacy, nested
from jaxbez.solver._options import Bounds, check, markdown_table, option
from jaxbez.solver._sqp import SQP

__all__ = ["METHODS", "SolverConfig", "options_reference"]

METHODS = {cls.name: cls for cls in (AugmentedLagrangian, SQP)}
"""The solving methods by name (``SolverConfig(method="sqp")``)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SolverConfig:
    """Budgets, tolerances, the method and modelling options of [`solve`][jaxbez.solver.solve]
    (keyword-only).

    The defaults solve the ``paper`` preset. Every option, with its allowed values and
    meaning, is in the table of ``docs/solver.md`` ("Options"), generated from these
    declarations; the method's own options are its dataclass's
    ([`AugmentedLagrangian`][jaxbez.solver.AugmentedLagrangian], [`SQP`][jaxbez.solver.SQP]).

    ``inner=`` is deprecated: ``inner="sqp"`` is ``method="sqp"`` and
    ``inner="gauss-newton"`` the default method.

    Examples:
        >>> import jaxbez
        >>> config = jaxbez.SolverConfig(method="sqp", num_starts=2)
        >>> config.method.name, config.num_starts
        ('sqp', 2)
    """

    mode: str = option(
        "certified",
        choices=("certified", "sampled"),
        doc="Constraints enforced during the solve: `'certified'` (speed and acceleration "
        "through Bernstein coefficients, which bound them for every `tau`) or `'sampled'` "
        "(the paper's). Success is always checked certified.",
    )
    objective: str = option(
        "energy", choices=("energy", "length"), doc="The cost: energy (m^2/s) or arc length (m)."
    )
    method: Method = option(
        AugmentedLagrangian(),
        choices=tuple(METHODS),
        doc="The solving method: a method object (`AugmentedLagrangian(...)`, `SQP(...)`, "
        "with its own options below) or its name.",
    )
    inner: dataclasses.InitVar[str | None] = None
    num_starts: int = option(
        1,
        bounds=Bounds(1, 1024),
        why="each start is one more solve of every scenario",
        doc="Initial guesses per scenario: the 45-degree guess, then the line guess, then "
        "random perturbations of the line.",
        host=True,
    )
    random_spread: float = option(
        1000.0,
        bounds=Bounds(0.0, 1e8, "(]"),
        why="metres",
        doc="Standard deviation of the random starts' offsets (m).",
        host=True,
    )
    seed: int = option(
        0,
        bounds=Bounds(0, 2**63 - 1),
        why="a jax.random seed",
        doc="Seed of the random starts.",
        host=True,
    )
    max_steps: int = option(
        300,
        bounds=Bounds(1, 10**6),
        why="an instance's whole budget",
        doc="Iterations per instance in all (the flat loop's budget, a repair's included).",
    )
    segment_steps: int = option(
        25,
        bounds=Bounds(1, 10**5),
        why="iterations between host visits",
        doc="Iterations between two host visits of the lane pool (finished lanes take "
        "new instances then).",
    )
    feasibility_tol: float = option(
        1e-6,
        bounds=Bounds(0.0, 1.0, "(]"),
        why="the rows are dimensionless",
        doc="KKT tolerance on `max(g, 0)` and on the complementarity `|min(-g, lambda)|` "
        "(dimensionless; `g` includes the margin).",
    )
    stationarity_tol: float = option(
        1e-4,
        bounds=Bounds(0.0, 1e6, "(]"),
        why="on the scaled Lagrangian's gradient",
        doc="KKT tolerance on the inf-norm of the Lagrangian's gradient in the scaled variables.",
    )
    constraint_margin: float = option(
        1e-4,
        bounds=Bounds(0.0, 1.0, "[)"),
        why="dimensionless",
        doc="The solver enforces `g <= -constraint_margin`, so that the returned point is "
        "strictly feasible.",
    )
    bound_depth: int = option(
        2,
        bounds=Bounds(0, 10),
        why="2**depth pieces per curve in every bound",
        doc="Subdivision depth of the certified Bernstein bounds.",
    )
    num_samples: int = option(
        32,
        bounds=Bounds(2, 10**4),
        why="samples per path",
        doc="Samples per path in `'sampled'` mode.",
    )
    separation_samples: int = option(
        16,
        bounds=Bounds(2, 4096),
        why="grid samples per path and pair",
        doc="Grid samples per path of the in-loop tracker search (the start uses twice as many).",
    )
    separation_starts: int = option(
        4,
        bounds=Bounds(1, 64),
        why="the grid's blocks per axis",
        doc="The start's grid is cut into `separation_starts**2` blocks, each refined once "
        "(at most `2 * separation_samples`).",
    )
    separation_trackers: int = option(
        3,
        bounds=Bounds(1, 256),
        why="tracked minima per pair",
        doc="Closest-point candidates tracked per vehicle pair from one evaluation to the "
        "next (at most `separation_starts**2`).",
    )
    separation_refine: int = option(
        2,
        bounds=Bounds(0, 100),
        why="Newton steps per tracker and iteration",
        doc="Newton steps per tracker and iteration.",
    )
    separation_search_every: int = option(
        4,
        bounds=Bounds(1, 10**5),
        why="iterations between grid searches",
        doc="The trackers' grid search (a new basin may take a slot) runs at the iterations "
        "`j` of an instance's pass with `(j mod segment_steps) mod separation_search_every "
        "== 0`; in the others the trackers are only refined.",
    )
    pair_slots: int = option(
        0,
        bounds=Bounds(0, 2**20),
        why="0 is automatic",
        doc="Vehicle pairs with trackers and rows in the loop, per instance: those whose "
        "certified distance bound is smallest, re-culled at every grid search (the final "
        "check is over all pairs). `0`: every pair for spatial separation, `4 m` for "
        "temporal separation (never more than the `m (m-1) / 2` pairs).",
    )
    certify_tol: float = option(
        1e-3,
        bounds=Bounds(0.0, 10.0, "(]"),
        why="metres: a looser one only rejects paths",
        doc="Absolute tolerance (m) of the branch-and-bound distance in the final check (the "
        "bound stays certified).",
    )
    batch_size: int = option(
        256,
        bounds=Bounds(1, 2**20),
        why="lanes held in memory at once",
        doc="Lanes of the pool (rounded up to a multiple of `group_size`): at most this many "
        "instances run at once. Bounds memory; one compilation for every batch.",
        host=True,
    )
    group_size: int = option(
        64,
        bounds=Bounds(1, 2**16),
        why="the compiled vmap's width",
        doc="Lanes computed together (the width of the compiled `vmap`); an instance's "
        "result may depend on it (round-off), not on the batch.",
    )
    length_scale: float = option(
        1000.0,
        bounds=Bounds(1e-3, 1e9, "(]"),
        why="outside, the scaled problem rounds away",
        doc="Metres per internal unit of the free variables.",
    )
    repair: bool = option(
        True,
        doc="An instance that stops `CONVERGED` while a cold dense distance search finds a "
        "violated separation starts over once, from its point, with fresh trackers.",
        host=True,
    )
    screen: bool = option(
        True,
        doc="Before solving, prove scenarios infeasible by the clearance bound; those get "
        "`INFEASIBLE` and are not attempted.",
        host=True,
    )
    progress: bool = option(False, doc="Show a progress bar over finished instances.", host=True)

    def __post_init__(self, inner):
        if isinstance(self.method, str):
            object.__setattr__(self, "method", _method_named(self.method))
        if inner is not None:
            object.__setattr__(self, "method", self._from_inner(inner))
        if not isinstance(self.method, Method):
            raise ValueError(
                f"method must be one of {sorted(METHODS)} or a method object "
                f"(AugmentedLagrangian(...), SQP(...)); got {self.method!r}."
            )
        check(self)
        if isinstance(self.method, SQP) and self.objective != "energy":
            raise ValueError(
                "method 'sqp' needs objective='energy' (its QP and line search "
                "use the energy's exact quadratic form)."
            )
        if self.separation_starts > 2 * self.separation_samples:
            raise ValueError("separation_starts must be <= 2 * separation_samples.")
        if self.separation_trackers > self.separation_starts**2:
            raise ValueError("separation_trackers must be <= separation_starts**2.")

    def _from_inner(self, inner) -> Method:
        """The method the deprecated ``inner=`` keyword names."""
        if inner in REMOVED:
            raise ValueError(REMOVED[inner])
        if inner not in INNER:
            raise ValueError(
                f"inner must be one of {tuple(INNER)}; got {inner!r} (deprecated: use method=)."
            )
        name = INNER[inner]
        warnings.warn(
            f"SolverConfig(inner={inner!r}) is deprecated; use SolverConfig(method={name!r}).",
            DeprecationWarning,
            stacklevel=4,
        )
        if self.method != AugmentedLagrangian():
            raise ValueError("give method= or the deprecated inner=, not both.")
        return METHODS[name]()

    @property
    def lanes(self) -> int:
        """The pool's lane count: ``batch_size`` rounded up to a multiple of ``group_size``."""
        return -(-self.batch_size // self.group_size) * self.group_size

    def compiled(self) -> SolverConfig:
        """This config with every host-side field at its default.

        The compiled kernels (the iteration, the repair's check, the final check) read
        only the other fields, so two configs that differ in host-side fields only
        (``num_starts``, ``seed``, ``batch_size``, ``repair``, ...; ``host`` in the
        options table) share every compilation: this is the key of the compilation
        caches, and the config the kernels are built from.
        """
        defaults = {f.name: f.default for f in dataclasses.fields(self) if f.metadata.get("host")}
        return dataclasses.replace(self, **defaults)

    @classmethod
    def tight(cls, **changes) -> SolverConfig:
        """The config for accurate derivatives of the optimum: KKT tolerances ``1e-8``.

        ``stationarity_tol`` and ``feasibility_tol`` ``1e-8``, ``max_steps`` 1000 and 80
        outer iterations of the augmented Lagrangian, other fields at their defaults (or
        ``changes``). ``docs/differentiation.md`` compares the derivatives at its optima
        and at the default config's with central differences; a tight solve costs more
        iterations than a default one.

        Examples:
            >>> import jaxbez
            >>> jaxbez.SolverConfig.tight().stationarity_tol
            1e-08
        """
        base = dict(
            stationarity_tol=1e-8,
            feasibility_tol=1e-8,
            max_steps=1000,
            method=AugmentedLagrangian(max_outer=80),
        )
        return cls(**{**base, **changes})

    # -- the document form (TOML files, the command line) --------------------------------
    def to_document(self) -> dict:
        """Every option as a dict: the method as a table ``{"name": ..., its options}``."""
        document = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        document["method"] = _method_document(self.method)
        return document

    @classmethod
    def from_document(cls, document: dict) -> SolverConfig:
        """A config from [`to_document`][jaxbez.solver.SolverConfig.to_document]'s form (missing
        keys: defaults).

        Also taken: the method as a name (``{"method": "sqp"}``), dotted keys for its
        options (``{"method.qp_iterations": 10}``, as the command line gives them), and
        the flat keys of earlier versions (``inner``, ``max_outer``, ...; with a
        DeprecationWarning).

        Raises:
            ValueError: an unknown key, naming the valid ones.
        """
        document = nested(dict(document))
        old = legacy(document)
        method = document.pop("method", old.pop("name", None))
        if isinstance(method, str) or method is None:
            method = {"name": method or AugmentedLagrangian.name}
        method = {**old, **dict(method)}
        fields = {f.name for f in dataclasses.fields(cls)} - {"method"}
        unknown = sorted(set(document) - fields)
        if unknown:
            raise ValueError(
                f"unknown solver option(s) {unknown}; valid: {sorted(fields | {'method'})}."
            )
        return cls(**document, method=_method_from(method))


def _method_named(name: str) -> Method:
    if name not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}; got {name!r}.")
    return METHODS[name]()


def _method_document(method: Method) -> dict:
    out = {"name": method.name}
    for field in dataclasses.fields(method):
        value = getattr(method, field.name)
        out[field.name] = dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value
    return out


def _method_from(table: dict) -> Method:
    table = dict(table)
    cls = METHODS.get(table.pop("name", AugmentedLagrangian.name))
    if cls is None:
        raise ValueError(f"method must be one of {sorted(METHODS)}.")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - names)
    if unknown:
        raise ValueError(
            f"unknown option(s) {unknown} of method {cls.name!r}; valid: {sorted(names)}."
        )
    if "inner" in table and isinstance(table["inner"], dict):
        table["inner"] = GaussNewton(**table["inner"])
    return cls(**table)


def options_reference() -> str:
    """The options reference page (``docs/generated/options.md``), from the declarations.

    ``python docs/generate.py`` writes it; a test checks that the page is current.
    """
    sections = [
        ("SolverConfig", SolverConfig, "", "The options of every solve: `SolverConfig(...)`."),
        (
            "AugmentedLagrangian",
            AugmentedLagrangian,
            "method.",
            "The default method's options: `SolverConfig(method=AugmentedLagrangian(...))`; "
            'on the command line and in a sweep file, `method.<option>` (method `"'
            + AugmentedLagrangian.name
            + '"`).',
        ),
        (
            "GaussNewton",
            GaussNewton,
            "method.inner.",
            "The augmented Lagrangian's inner minimiser: "
            "`AugmentedLagrangian(inner=GaussNewton(...))`.",
        ),
        (
            "SQP",
            SQP,
            "method.",
            'The SQP method\'s options: `SolverConfig(method=SQP(...))` (method `"sqp"`).',
        ),
    ]
    parts = [
        "<!-- Generated by `python docs/generate.py` from the option declarations in "
        "jaxbez/solver; do not edit. -->\n",
        "# Options reference\n",
        "Every option, its default, the values it allows (and why the range ends where it "
        "does) and what it means. `docs/solver.md` says how to choose a method.\n",
    ]
    for title, cls, prefix, intro in sections:
        parts += [f"## {title}\n", intro + "\n", markdown_table(cls, prefix=prefix)]
    return "\n".join(parts)
