"""The README and the user pages of the docs name only what exists: every ``jaxbez.*``
name resolves, every repository path exists, no page cites an issue number (the generated
options page is checked in tests/test_solver_config.py)."""

import importlib
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).parents[1]
# The user pages: the README and docs/ (the developer notes keep their history as written,
# and CHANGELOG.md names what was removed).
PAGES = [
    ROOT / "README.md",
    *sorted(p for p in (ROOT / "docs").rglob("*.md") if not p.name.startswith("devnotes")),
]
NAME = re.compile(r"(?<![\w./-])jaxbez(?:\.[A-Za-z_]\w*)+")
PATH = re.compile(r"(?<![\w/.-])((?:docs|experiments|jaxbez|tests|\.ci)/[\w./-]*[\w/])")


def resolve(dotted: str):
    """The object ``dotted`` names: the longest importable module, then attributes."""
    parts = dotted.split(".")
    for split in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:split]))
        except ImportError:
            continue
        for attr in parts[split:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


def _names(text: str) -> set[str]:
    return {m.group(0).rstrip(".") for m in NAME.finditer(text)}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_jaxbez_name_a_page_mentions_resolves(page):
    missing = []
    for name in sorted(_names(page.read_text())):
        try:
            resolve(name)
        except (ImportError, AttributeError):
            missing.append(name)
    assert not missing, f"{page.name} names what does not exist: {missing}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_repository_path_a_page_mentions_exists(page):
    text = page.read_text()
    paths = {m.group(1) for m in PATH.finditer(text)}
    missing = sorted(p for p in paths if not (ROOT / p).exists())
    assert not missing, f"{page.name} names paths that do not exist: {missing}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_user_pages_cite_no_issue_numbers(page):
    found = re.findall(r"\b[Ii]ssues? \d+", page.read_text())
    assert not found, f"{page.name}: {found} (history goes to docs/devnotes.md)"


def test_the_checks_catch_what_they_should():
    assert _names("use `jaxbez.solve` and jaxbez.solver.SQP.") == {
        "jaxbez.solve",
        "jaxbez.solver.SQP",
    }
    with pytest.raises(AttributeError):
        resolve("jaxbez.solver.no_such_name")
    assert resolve("jaxbez.solver.rows.cold_rows") is not None
    assert {m.group(1) for m in PATH.finditer("see `docs/solver.md`, and jaxbez/x.py.")} == {
        "docs/solver.md",
        "jaxbez/x.py",
    }


@pytest.mark.slow
def test_the_readme_quick_start_runs():
    """The README's quick start, as written (its own assertion included)."""
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) == 1 and "jaxbez.solve(scen)" in blocks[0]
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    assert namespace["solution"].num_scenarios == 64
    assert len(namespace["frame"]) == 64


@pytest.mark.slow
def test_the_testing_pages_example_passes_as_written(tmp_path):
    """docs/testing.md's example test file, run by pytest as a user would (the plugin's
    fixtures, SLSQP as the reference)."""
    import subprocess
    import sys

    text = (ROOT / "docs" / "testing.md").read_text()
    example = text.split("## A full example", 1)[1]
    block = re.search(r"```python\n(.*?)```", example, re.S).group(1)
    assert "assert_matches_reference" in block and "def test_" in block
    (tmp_path / "test_against_slsqp.py").write_text(block)
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-n", "0", "-p", "no:cacheprovider", "-rA"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "2 passed" in done.stdout
