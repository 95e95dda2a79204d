"""The test session's guard against a worker that crashed (tests/conftest.py).

A test that kills its pytest-xdist worker is run once more in a fresh process at the
end of the session: the session passes if it passes there (and nothing else failed),
and fails if it crashes again.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

CRASHES = """
import os, pathlib
def test_crashes_{which}():
    mark = pathlib.Path("crashed-once")
    if {always} or not mark.exists():
        mark.write_text("")
        os.kill(os.getpid(), 11)
def test_passes():
    assert 1 + 1 == 2
"""


def _session(tmp_path, always: bool):
    shutil.copy(Path(__file__).with_name("conftest.py"), tmp_path / "conftest.py")
    (tmp_path / "test_demo.py").write_text(CRASHES.format(which="x", always=always))
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-n",
            "1",
            "--max-worker-restart",
            "2",
            "-p",
            "no:cacheprovider",
            "-o",
            "addopts=",
            "-q",
            "test_demo.py",
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.mark.slow
def test_a_test_that_crashed_once_is_run_again_and_named(tmp_path):
    done = _session(tmp_path, always=False)
    assert done.returncode == 0, done.stdout[-3000:]
    assert "test_demo.py::test_crashes_x: run again in a fresh process: passed" in done.stdout
    assert "1 crashed a worker, passed again" in done.stdout


@pytest.mark.slow
def test_a_test_that_crashes_again_fails_the_session(tmp_path):
    done = _session(tmp_path, always=True)
    assert done.returncode == 1, done.stdout[-3000:]
    assert "test_crashes_x: run again in a fresh process: not run again or failed" in done.stdout
    assert "passed again" not in done.stdout.splitlines()[-1]


def test_a_worker_near_its_mapping_limit_drops_jaxs_caches(monkeypatch):
    import ctypes
    import mmap

    import conftest
    import jax

    # The count is this process's: a new mapping (split in two by its protections) adds two.
    before = conftest._mapping_count()
    region = mmap.mmap(-1, 2 * mmap.PAGESIZE)
    address = ctypes.addressof(ctypes.c_char.from_buffer(region))
    ctypes.CDLL(None).mprotect(ctypes.c_void_p(address), mmap.PAGESIZE, mmap.PROT_READ)
    assert conftest._mapping_count() >= before + 2
    del address
    region.close()

    cleared = []
    monkeypatch.setattr(jax, "clear_caches", lambda: cleared.append(True))
    mark = conftest._CLEAR_ABOVE
    monkeypatch.setattr(conftest, "_mapping_count", lambda: mark)
    conftest.pytest_runtest_teardown(None)
    assert cleared == []
    monkeypatch.setattr(conftest, "_mapping_count", lambda: mark + 1)
    conftest.pytest_runtest_teardown(None)
    assert cleared == [True]
