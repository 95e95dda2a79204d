"""A sweep's directory: the spec, the Parquet dataset written chunk by chunk, the summary.

``DIR/sweep.toml`` (the resolved spec), ``DIR/results.parquet/part-NNNNNN.parquet``
(one file per finished chunk: a Parquet dataset that pandas, polars, DuckDB and
pyarrow read as one table), ``DIR/summary.csv`` and the figures; with
``store_paths``, ``DIR/paths.parquet/part-NNNNNN.parquet`` too, written before the
chunk's results part (a chunk with results always has its paths). A part file appears
only complete: it is written under a hidden temporary name, flushed to disk and
renamed (atomic on POSIX), so a run stopped at any instant, ``kill -9`` included,
leaves whole chunks and at most a temporary file, which the next run removes.
"""

from __future__ import annotations

import os
import pathlib

import numpy as np

from jaxbez.sweep._spec import SweepSpec, load_spec

__all__ = [
    "PATHS",
    "RESULTS",
    "SPEC",
    "SUMMARY",
    "done_chunks",
    "prepare",
    "read_paths",
    "read_results",
    "write_part",
]

RESULTS = "results.parquet"
PATHS = "paths.parquet"
SPEC = "sweep.toml"
SUMMARY = "summary.csv"


def _parts(out: pathlib.Path) -> pathlib.Path:
    return pathlib.Path(out) / RESULTS


def prepare(out, spec: SweepSpec) -> None:
    """Makes ``out`` for ``spec``, or checks that it already holds the same sweep.

    Raises:
        ValueError: ``out`` holds a sweep with another spec (the differences named),
            or results without a spec.
    """
    out = pathlib.Path(out)
    parts = _parts(out)
    if (out / SPEC).exists():
        differences = load_spec(out / SPEC).differences(spec)
        if differences:
            raise ValueError(
                f"{out} holds another sweep; its spec differs in: "
                + "; ".join(differences)
                + ". Use a new directory, or the same spec to resume."
            )
    elif parts.exists() and any(parts.glob("part-*.parquet")):
        raise ValueError(f"{parts} has results but {out / SPEC} is missing: not a resumable sweep.")
    else:
        out.mkdir(parents=True, exist_ok=True)
        _atomic_write(out / SPEC, spec.to_toml().encode())
    parts.mkdir(exist_ok=True)
    for temporary in parts.glob(".part-*.tmp*"):  # a chunk cut off by a stop
        temporary.unlink()
    if spec.store_paths:
        (out / PATHS).mkdir(exist_ok=True)
        for temporary in (out / PATHS).glob(".part-*.tmp*"):
            temporary.unlink()
    names = {f"part-{chunk:06d}.parquet" for chunk in range(spec.num_chunks)}
    strays = sorted(p.name for p in parts.glob("part-*.parquet") if p.name not in names)
    if strays:  # read in, they would duplicate rows and skew the summary
        raise ValueError(
            f"{parts} holds files that are not chunks of this sweep (it has "
            f"{spec.num_chunks}): {strays}. Remove them, or use a new directory."
        )


def done_chunks(out) -> set[int]:
    """The chunks whose part file is in ``out`` (each complete by construction)."""
    return {int(p.stem.split("-")[1]) for p in _parts(out).glob("part-*.parquet")}


def _fsync_dir(path: pathlib.Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # not on every platform
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(path: pathlib.Path, data: bytes) -> None:
    temporary = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with temporary.open("wb") as file:
        file.write(data)
        file.flush()
        os.fsync(file.fileno())
    os.replace(temporary, path)
    _fsync_dir(path.parent)


def _write_table(directory: pathlib.Path, chunk: int, table) -> pathlib.Path:
    import pyarrow.parquet as pq

    path = directory / f"part-{chunk:06d}.parquet"
    temporary = path.with_name(f".part-{chunk:06d}.tmp{os.getpid()}")
    pq.write_table(table, temporary)
    with temporary.open("rb+") as file:
        os.fsync(file.fileno())
    os.replace(temporary, path)
    _fsync_dir(path.parent)
    return path


def write_part(out, chunk: int, columns: dict) -> pathlib.Path:
    """Writes one chunk's columns as ``part-<chunk>.parquet``, atomically (its paths
    first, when the columns hold them)."""
    import pyarrow as pa

    from jaxbez.sweep._work import PATHS_KEY

    columns = dict(columns)
    paths = columns.pop(PATHS_KEY, None)
    if paths is not None:
        ctrl = np.ascontiguousarray(paths["ctrl"], np.float64)
        flat = pa.FixedSizeListArray.from_arrays(pa.array(ctrl.reshape(-1)), ctrl.shape[1])
        table = pa.table(
            {k: paths[k] for k in ("chunk", "cell", "index")} | {"ctrl": flat},
            metadata={"ctrl_shape": ",".join(map(str, paths["shape"]))},
        )
        (pathlib.Path(out) / PATHS).mkdir(exist_ok=True)
        _write_table(pathlib.Path(out) / PATHS, chunk, table)
    return _write_table(_parts(out), chunk, pa.table(columns))


def read_paths(out):
    """The control points a sweep stored (``store_paths=True``), rows in chunk order.

    Returns:
        ``(keys, ctrl)``: a pandas DataFrame with ``chunk``, ``cell`` and ``index`` (the
        same keys as the results' rows), and ``ctrl``, ``(N, m, n+1, d)`` control
        points in metres (row ``k`` is the scenario of ``keys`` row ``k``).

    Raises:
        FileNotFoundError: the sweep stored no paths.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((pathlib.Path(out) / PATHS).glob("part-*.parquet"))
    done = done_chunks(out)
    files = [f for f in files if int(f.stem.split("-")[1]) in done]  # with results only
    if not files:
        raise FileNotFoundError(f"{pathlib.Path(out) / PATHS} has no paths (store_paths=True).")
    table = pa.concat_tables([pq.read_table(f) for f in files])
    shape = tuple(int(x) for x in table.schema.metadata[b"ctrl_shape"].decode().split(","))
    flat = table.column("ctrl").combine_chunks().flatten().to_numpy(zero_copy_only=False)
    keys = table.select(["chunk", "cell", "index"]).to_pandas()
    return keys, flat.reshape(len(keys), *shape)


def read_results(out, columns=None):
    """The sweep's dataset as one ``pyarrow.Table``, rows in chunk order.

    Args:
        out: the sweep's directory.
        columns: column names to read (default: all); reading a few bounds memory.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted(_parts(out).glob("part-*.parquet"))
    if not files:
        raise FileNotFoundError(f"{_parts(out)} has no results yet.")
    return pa.concat_tables([pq.read_table(f, columns=columns) for f in files])
