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


RAW_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|attr|mod|data|exc|obj|const):`")


def _docstrings():
    """``(where, docstring)`` of every module, class, function and attribute docstring in
    the package, read from the source (private names too: they render when re-exported)."""
    import ast

    for path in sorted((ROOT / "jaxbez").rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if not isinstance(body, list):
                continue
            for child in body:
                if isinstance(child, ast.Expr) and isinstance(child.value, ast.Constant):
                    if isinstance(child.value.value, str):
                        yield f"{path.relative_to(ROOT)}:{child.lineno}", child.value.value


def test_no_docstring_has_a_raw_sphinx_role():
    """mkdocstrings renders Markdown cross-references (``[`solve`][jaxbez.solve]``); a
    Sphinx role would show as raw text in the API reference."""
    found = [where for where, text in _docstrings() if RAW_ROLE.search(text)]
    assert not found, f"raw Sphinx roles in docstrings: {found[:10]}"


def _returns_items():
    """``(path, name, annotation)`` of every Returns item in the package's docstrings, parsed
    by griffe with the API reference's options (mkdocs.yml)."""
    import griffe

    package = griffe.load(
        "jaxbez",
        search_paths=[str(ROOT)],
        docstring_parser="google",
        docstring_options={"returns_multiple_items": False, "warn_missing_types": False},
        resolve_aliases=False,
    )
    stack = [package]
    while stack:
        for member in list(stack.pop().members.values()):
            if member.is_alias:
                continue
            for section in member.docstring.parsed if member.docstring else ():
                if section.kind.value == "returns":
                    for item in section.value:
                        yield member.path, item.name, str(item.annotation or "")
            if member.is_module or member.is_class:
                stack.append(member)


def test_every_returns_section_parses_as_a_description():
    """A Returns section's first line is read as ``type: description`` up to its first
    colon: "A :class:`X` with ..." rendered as a return value named "A"."""
    items = list(_returns_items())
    assert len(items) > 50
    bad = [(path, name) for path, name, _ in items if name]
    assert not bad, f"Returns sections parsed with a name (a colon in their first line): {bad}"


def test_the_checks_catch_what_they_should():
    assert RAW_ROLE.search("see :func:`jaxbez.solve`") and RAW_ROLE.search(":class:`~x.Y`")
    assert not RAW_ROLE.search("see [`solve`][jaxbez.solve]")
    assert sum(1 for _ in _docstrings()) > 300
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


# The user pages whose Python examples run here, in order, each page in one namespace
# (its blocks build on each other). The README and docs/testing.md have their own tests.
EXAMPLE_PAGES = [
    "docs/getting-started.md",
    "docs/problem.md",
    "docs/solver.md",
    "docs/differentiation.md",
    "docs/sweeps.md",
    "docs/plotting.md",
    "docs/dynamics.md",
    "docs/fleets.md",
    "docs/reference.md",
]


# The examples run on one pytest-xdist worker, one after another: they solve and
# differentiate the same shapes, so each one after the first reuses compiled code.
ON_ONE_WORKER = pytest.mark.xdist_group("doc_examples")


def _python_blocks(page: pathlib.Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", page.read_text(), re.S | re.M)


def test_every_python_example_of_the_user_pages_is_run_by_a_test():
    with_examples = {str(p.relative_to(ROOT)) for p in PAGES if _python_blocks(p)} - {
        "README.md",
        "docs/testing.md",
    }
    assert with_examples == set(EXAMPLE_PAGES)


@pytest.mark.slow
@ON_ONE_WORKER
@pytest.mark.parametrize("page", EXAMPLE_PAGES)
def test_a_pages_python_examples_run_as_written(page, tmp_path, monkeypatch):
    """Every ``python`` block of the page, as written, in a fresh directory, as a script
    runs (``__name__`` is ``"__main__"``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    blocks = _python_blocks(ROOT / page)
    assert blocks
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__main__"}
    try:
        for k, block in enumerate(blocks):
            exec(compile(block, f"{page} (block {k + 1})", "exec"), namespace)
    finally:
        plt.close("all")


def _command_lines(text: str) -> list[str]:
    """The ``jaxbez ...`` command lines of a page's bash blocks (continuations joined,
    comments and ``[optional]`` syntax dropped)."""
    lines = []
    for block in re.findall(r"^```bash\n(.*?)^```", text, re.S | re.M):
        for line in block.replace("\\\n", " ").splitlines():
            line = re.sub(r"\[[^]]*\]", "", line.split("#", 1)[0])
            if "jaxbez " in line:
                lines.append(line[line.index("jaxbez ") :].strip())
    return lines


def test_every_documented_command_line_parses():
    """Each ``jaxbez`` command of the README and the user pages is one the CLI takes:
    its subcommand, options and values parse, and a sweep's spec builds."""
    from jaxbez import cli

    parser = cli.build_parser()
    commands = [c for page in PAGES for c in _command_lines(page.read_text())]
    assert len(commands) >= 6
    for command in commands:
        argv = command.split()[1:]
        args = parser.parse_args(argv)
        if argv[0] == "sweep" and "--spec" not in argv:
            spec = cli._sweep_spec(args)
            assert spec.total > 0, command


def _script_lines(text: str) -> list[tuple[str, list[str]]]:
    """The ``python experiments/...`` command lines of a page's bash blocks: (script,
    arguments), continuations joined, comments and environment assignments dropped."""
    lines = []
    for block in re.findall(r"^```bash\n(.*?)^```", text, re.S | re.M):
        for line in block.replace("\\\n", " ").splitlines():
            words = line.split("#", 1)[0].split()
            if "python" in words and words.index("python") + 1 < len(words):
                script, *argv = words[words.index("python") + 1 :]
                if script.startswith("experiments/"):
                    lines.append((script, argv))
    return lines


class _Parsed(Exception):
    """Raised in place of the work once a script's command line has parsed."""


@pytest.fixture
def stop_after_parsing(monkeypatch):
    """``argparse`` parses as usual, then raises `_Parsed` instead of returning."""
    import argparse

    original = argparse.ArgumentParser.parse_args

    def parse_then_stop(self, args=None, namespace=None):
        original(self, args, namespace)
        raise _Parsed

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_then_stop)


def test_every_documented_experiment_command_parses(monkeypatch, stop_after_parsing):
    """Each ``python experiments/...`` command of the README and the user pages names a
    script that exists and whose parser takes the options and values as written (the
    script is run as ``__main__`` up to its ``parse_args``); a script without a parser
    is documented without arguments."""
    import runpy
    import sys

    commands = [c for page in PAGES for c in _script_lines(page.read_text())]
    assert len(commands) >= 30
    for script, argv in commands:
        path = ROOT / script
        assert path.is_file(), script
        if "argparse" not in path.read_text():
            assert argv == [], (script, argv)
            continue
        monkeypatch.setattr(sys, "argv", [str(path), *argv])
        with pytest.raises(_Parsed):
            runpy.run_path(str(path), run_name="__main__")


def test_the_script_command_check_catches_a_wrong_option(monkeypatch, stop_after_parsing):
    """The check above fails on an option a script does not take."""
    import runpy
    import sys

    path = ROOT / "experiments" / "zones_sweep.py"
    monkeypatch.setattr(sys, "argv", [str(path), "--no-such-option", "1"])
    with pytest.raises(SystemExit):
        runpy.run_path(str(path), run_name="__main__")
    assert _script_lines("```bash\nA=1 python experiments/x.py --a 1 \\\n  --b 2  # c\n```\n") == [
        ("experiments/x.py", ["--a", "1", "--b", "2"])
    ]


@pytest.mark.slow
@ON_ONE_WORKER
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
@ON_ONE_WORKER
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
