"""The package's layering (docs/architecture.md): imports go down, no cycle, and no
module uses another module's underscore names (a package's own private modules aside)."""

import ast
import pathlib

import pytest

import jaxbez

ROOT = pathlib.Path(jaxbez.__file__).parent

# Bottom to top; a module may import only from its own layer's package or lower layers.
LAYERS = [
    [
        "jaxbez._types",
        "jaxbez._numerics",
        "jaxbez._checks",
        "jaxbez._threads",
        "jaxbez._chunks",
        "jaxbez._cache",
    ],
    ["jaxbez.bezier", "jaxbez.scenarios"],
    ["jaxbez.distance"],
    [
        "jaxbez.problem",
        "jaxbez.feasibility",
        "jaxbez.verify",
        "jaxbez.linesearch",
        "jaxbez.airframe",
    ],
    ["jaxbez.solver"],
    ["jaxbez.reference", "jaxbez.analysis", "jaxbez.tables", "jaxbez.dynamics", "jaxbez.arrival"],
    ["jaxbez.plotting"],
    ["jaxbez.paper", "jaxbez.sweep", "jaxbez.testing"],
    ["jaxbez.cli", "jaxbez"],
]


def module_name(path: pathlib.Path) -> str:
    parts = ["jaxbez", *path.relative_to(ROOT).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in ROOT.rglob("*.py")}


def layer(module: str) -> int:
    for level, names in enumerate(LAYERS):
        for name in names:
            if module == name or (name != "jaxbez" and module.startswith(name + ".")):
                return level
    raise AssertionError(f"{module} is in no layer of LAYERS")


def package(module: str) -> str:
    return module if MODULES[module].name == "__init__.py" else module.rsplit(".", 1)[0]


def imports(module: str):
    """``(target module, imported name or None)`` of every jaxbez import, lazy ones too."""
    for node in ast.walk(ast.parse(MODULES[module].read_text())):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("jaxbez"):
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                yield (full, None) if full in MODULES else (node.module, alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("jaxbez"):
                    yield alias.name, None


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_go_down_and_private_names_stay_in_their_package(module):
    for target, name in imports(module):
        if target == "jaxbez" and module in ("jaxbez.cli", "jaxbez.reference._batch"):
            continue  # float64 and the version, in the CLI and the scipy worker processes
        same_package = package(target) == package(module) or target.startswith(module + ".")
        assert same_package or layer(target) <= layer(module), f"{module} imports {target}"
        if name is not None and name.startswith("_"):
            assert package(target) == package(module), f"{module} uses {target}.{name}"
        if name is None and target.rsplit(".", 1)[-1].startswith("_"):
            assert package(target) == package(module), f"{module} imports {target}"


def test_no_import_cycle():
    # Imports for annotations only (under ``if TYPE_CHECKING``) do not run: no cycle.
    graph = {
        m: {t for t in runtime_imports(MODULES[m]) if t in MODULES and t != m} for m in MODULES
    }
    state = {}

    def visit(node, path):
        state[node] = "open"
        for nxt in graph[node]:
            assert state.get(nxt) != "open", " -> ".join([*path, node, nxt])
            if nxt not in state:
                visit(nxt, [*path, node])
        state[node] = "done"

    for node in graph:
        if node not in state:
            visit(node, [])


def test_the_verifier_shares_no_code_with_the_problem_or_the_solver():
    targets = {t for t, _ in imports("jaxbez.verify")}
    assert not {t for t in targets if t.startswith(("jaxbez.problem", "jaxbez.solver"))}


def test_no_module_reads_another_modules_underscore_attributes():
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
                owner = f"jaxbez.{node.value.id}"
                others = [m for m in MODULES if m.endswith("." + node.value.id) or m == owner]
                assert not any(package(m) != package(module) for m in others), (
                    f"{module} uses {node.value.id}.{node.attr}"
                )


# Inside the solver package, bottom to top (runtime imports; annotations aside): the
# problem's rows, then the shared lane core, the methods, the config that names them,
# the kernels and the pool's bookkeeping, and the entry points.
SOLVER_LAYERS = [
    ["_options", "_legacy", "_solution", "_linearization"],
    ["_scaling", "_slots"],
    ["_airframe_rows"],
    ["_kinematic"],
    ["rows"],
    ["_tracked", "_curvature", "_qp"],
    ["_core", "_lagrangian"],
    ["_gauss_newton", "_sqp_rows"],
    ["_al", "_sqp"],
    ["_config"],
    ["_certification", "_kernel", "_lanes"],
    ["_pool", "_adjoint"],
    ["_driver"],
    ["__init__"],
]


def runtime_imports(path: pathlib.Path):
    """The jaxbez modules a file imports when it runs (not under ``if TYPE_CHECKING``)."""

    def walk(nodes):
        for node in nodes:
            if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING":
                yield from walk(node.orelse)
                continue
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("jaxbez"):
                for alias in node.names:
                    full = f"{node.module}.{alias.name}"
                    yield full if full in MODULES else node.module
            for child in ast.iter_child_nodes(node):
                yield from walk([child])

    yield from walk(ast.parse(path.read_text()).body)


def test_the_solver_packages_modules_are_layered_and_private():
    solver = ROOT / "solver"
    files = sorted(p.stem for p in solver.glob("*.py"))
    listed = [name for names in SOLVER_LAYERS for name in names]
    assert sorted(listed) == files, "every solver module in SOLVER_LAYERS"
    level = {name: k for k, names in enumerate(SOLVER_LAYERS) for name in names}
    for name in files:
        for target in runtime_imports(solver / f"{name}.py"):
            if target.startswith("jaxbez.solver.") or target == "jaxbez.solver":
                other = "__init__" if target == "jaxbez.solver" else target.split(".")[2]
                assert level[other] <= level[name], f"solver.{name} imports solver.{other}"
    # Public by name: the package and the rows the reference solvers share; the rest is
    # reached through jaxbez.solver's namespace.
    assert [name for name in files if not name.startswith("_")] == ["rows"]
    import jaxbez.solver

    for name in jaxbez.solver.__all__:
        assert not name.startswith("_") and hasattr(jaxbez.solver, name), name
