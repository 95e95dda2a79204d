"""Where the test suite's time goes: compilation, lowering and tracing per test.

Runs pytest (the arguments after ``--``; default the whole suite, as CI does) with this
file loaded as a plugin in every pytest-xdist worker. Per test it records JAX's
monitoring events (backend compilation, lowering to MLIR, tracing, persistent-cache
hits) and the name and time of every XLA compilation, one JSON line per test in
``--out`` (a directory, one file per worker); then prints the totals, the programs that
took longest to compile, and the tests that spent most on compilation.

Usage:
    python experiments/profile_test_suite.py [--out DIR] [--top 25] [-- PYTEST_ARGS...]
"""

from __future__ import annotations

import argparse
import collections
import json
import logging
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time

OUT_VARIABLE = "JAXBEZ_TEST_PROFILE_DIR"
BACKEND = "/jax/core/compile/backend_compile_duration"
LOWER = "/jax/core/compile/jaxpr_to_mlir_module_duration"
TRACE = "/jax/core/compile/jaxpr_trace_duration"
SAVED = "/jax/compilation_cache/compile_time_saved_sec"
COMPILED = re.compile(r"Finished XLA compilation of (.+?) in ([0-9.e-]+) sec")

# ------------------------------------------------------------ the plugin (in workers)

_record: dict = {"events": {}, "programs": []}


def _on_event(event, duration, **kwargs):
    entry = _record["events"].setdefault(event, [0, 0.0])
    entry[0] += 1
    entry[1] += duration


class _Compilations(logging.Handler):
    def emit(self, record):
        found = COMPILED.search(record.getMessage())
        if found:
            _record["programs"].append((found.group(1), float(found.group(2))))


def pytest_configure(config):
    if OUT_VARIABLE not in os.environ:
        return
    import jax
    import jax.monitoring

    jax.monitoring.register_event_duration_secs_listener(_on_event)
    handler = _Compilations(level=logging.DEBUG)
    for name in ("jax._src.dispatch", "jax._src.interpreters.pxla", "jax._src.compiler"):
        logging.getLogger(name).addHandler(handler)
    jax.config.update("jax_log_compiles", True)


def pytest_runtest_protocol(item, nextitem):
    if OUT_VARIABLE not in os.environ:
        return None
    _record["events"], _record["programs"] = {}, []
    _record["start"] = time.perf_counter()
    return None


def pytest_runtest_logfinish(nodeid, location):
    if OUT_VARIABLE not in os.environ or "start" not in _record:
        return
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    line = {
        "id": nodeid,
        "wall": time.perf_counter() - _record.pop("start"),
        "events": _record["events"],
        "programs": _record["programs"],
    }
    with open(pathlib.Path(os.environ[OUT_VARIABLE]) / f"{worker}.jsonl", "a") as out:
        out.write(json.dumps(line) + "\n")


# ------------------------------------------------------------------ the report


def report(directory: pathlib.Path, top: int) -> None:
    records = [json.loads(line) for f in directory.glob("*.jsonl") for line in f.open()]
    seconds = collections.Counter()
    counts = collections.Counter()
    for r in records:
        for event, (n, t) in r["events"].items():
            seconds[event] += t
            counts[event] += n
    wall = sum(r["wall"] for r in records) / 60
    print(f"{len(records)} tests, {wall:.1f} worker-minutes")
    for label, event in (("backend compilation", BACKEND), ("lowering", LOWER), ("tracing", TRACE)):
        print(f"  {label}: {seconds[event] / 60:.1f} min over {counts[event]}")
    print(f"  persistent cache: {counts[SAVED]} programs, {seconds[SAVED] / 60:.1f} min saved")
    by_program, compiled = collections.Counter(), collections.Counter()
    for r in records:
        for name, t in r["programs"]:
            by_program[name] += t
            compiled[name] += 1
    print("programs by compile time (s, compilations):")
    for name, t in by_program.most_common(top):
        print(f"  {t:7.1f}  {compiled[name]:5d}  {name}")
    print("tests by compile time (s of their wall time):")
    ranked = sorted(records, key=lambda r: -r["events"].get(BACKEND, [0, 0.0])[1])
    for r in ranked[:top]:
        print(f"  {r['events'].get(BACKEND, [0, 0.0])[1]:6.1f} of {r['wall']:6.1f}  {r['id']}")


def main() -> None:
    argv = sys.argv[1:]
    pytest_args = argv[argv.index("--") + 1 :] if "--" in argv else []
    own = argv[: argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=pathlib.Path, default=None)
    parser.add_argument("--top", type=int, default=25)
    args = parser.parse_args(own)
    out = args.out or pathlib.Path(tempfile.mkdtemp(prefix="jaxbez-test-profile-"))
    out.mkdir(parents=True, exist_ok=True)
    here = pathlib.Path(__file__).resolve().parent
    env = dict(os.environ, **{OUT_VARIABLE: str(out)})
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(here), env.get("PYTHONPATH")]))
    command = [sys.executable, "-m", "pytest", "-p", "profile_test_suite", *pytest_args]
    done = subprocess.run(command, cwd=here.parent, env=env)
    print(f"pytest exited with {done.returncode}; records in {out}")
    report(out, args.top)


if __name__ == "__main__":
    main()
