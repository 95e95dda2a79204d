"""The scripts in ``experiments/`` still fit the package: they import, and every
``module.name`` they use on a jaxbez module exists (a moved function breaks a script
silently otherwise: CI does not run them)."""

import ast
import importlib
import importlib.util
import pathlib
import types

import pytest

EXPERIMENTS = sorted((pathlib.Path(__file__).parents[1] / "experiments").glob("*.py"))


def _resolve(node, names: dict):
    """The object an ``a.b.c`` expression denotes, where ``a`` is a known name; else None."""
    if isinstance(node, ast.Name):
        return names.get(node.id)
    if isinstance(node, ast.Attribute):
        owner = _resolve(node.value, names)
        if isinstance(owner, types.ModuleType):
            return getattr(owner, node.attr, None)
    return None


def _jaxbez_names(tree: ast.Module) -> dict:
    """Names bound by the script's ``import jaxbez...`` and ``from jaxbez... import``."""
    names = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "jaxbez":
                    module = importlib.import_module(alias.name)
                    names[alias.asname or "jaxbez"] = (
                        module if alias.asname else importlib.import_module("jaxbez")
                    )
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "jaxbez":
            module = importlib.import_module(node.module)
            for alias in node.names:
                value = getattr(module, alias.name, None)
                if value is None:  # a submodule its package does not import
                    value = importlib.import_module(f"{node.module}.{alias.name}")
                names[alias.asname or alias.name] = value
    return names


def missing_names(source: str) -> list[str]:
    """``module.name`` uses in ``source`` whose jaxbez module has no such name."""
    tree = ast.parse(source)
    names = _jaxbez_names(tree)
    missing = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            owner = _resolve(node.value, names)
            is_jaxbez = isinstance(owner, types.ModuleType) and owner.__name__.startswith("jaxbez")
            if is_jaxbez and not hasattr(owner, node.attr):
                missing.append(f"{owner.__name__}.{node.attr} (line {node.lineno})")
    return missing


@pytest.mark.parametrize("path", EXPERIMENTS, ids=lambda p: p.name)
def test_experiment_imports_and_uses_existing_names(path):
    spec = importlib.util.spec_from_file_location(f"experiment_{path.stem}", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)  # top-level code only: main() is behind __main__
    assert callable(script.main) and script.__doc__
    assert missing_names(path.read_text()) == []


def test_the_check_finds_a_moved_name():
    use = "from jaxbez import reference\nreference.{}\n"
    assert missing_names(use.format("solve_scipy_batch")) == []
    assert missing_names(use.format("_worker_environment")) == [
        "jaxbez.reference._worker_environment (line 2)"
    ]
    assert missing_names("import jaxbez\njaxbez.solver.no_such_thing\n") == [
        "jaxbez.solver.no_such_thing (line 2)"
    ]
