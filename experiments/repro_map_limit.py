"""XLA's segmentation fault when a process runs out of memory mappings.

Linux caps the memory mappings of a process (``vm.max_map_count``, 65530 by default)
and every program XLA compiles for the CPU keeps a few of its own. This script fills
the process with small anonymous mappings until ``--leave`` are left below the cap,
then compiles ``--programs`` small jitted programs with the persistent compilation
cache on (a fresh directory), printing the mapping count as it goes. With jaxlib 0.10.2,
``--leave 300`` ends in ``LLVM compilation error: Cannot allocate memory`` and a
segmentation fault inside ``jax._src.compilation_cache.put_executable_and_time``
(exit code 139): the frame of the pytest-xdist worker crashes in docs/devnotes.md.
``--leave 20000`` compiles them all.

Usage:
    python experiments/repro_map_limit.py [--leave 300] [--programs 200]
"""

from __future__ import annotations

import argparse
import ctypes
import faulthandler
import mmap
import tempfile

import jax
import jax.numpy as jnp

PAGE = mmap.PAGESIZE


def mapping_count() -> int:
    with open("/proc/self/maps", "rb") as maps:
        return sum(1 for _ in maps)


def fill_mappings(leave: int) -> list[mmap.mmap]:
    """Anonymous two-page mappings, the first page made read-only so that neighbours
    never merge into one mapping, until ``leave`` are left below the cap."""
    with open("/proc/sys/vm/max_map_count") as file:
        limit = int(file.read())
    libc = ctypes.CDLL(None)
    kept = []
    while mapping_count() < limit - leave:
        for _ in range(500):
            region = mmap.mmap(-1, 2 * PAGE)
            address = ctypes.addressof(ctypes.c_char.from_buffer(region))
            libc.mprotect(ctypes.c_void_p(address), PAGE, mmap.PROT_READ)
            kept.append(region)
    print(f"{mapping_count()} mappings, limit {limit}", flush=True)
    return kept


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--leave", type=int, default=300)
    parser.add_argument("--programs", type=int, default=200)
    args = parser.parse_args()
    faulthandler.enable()
    jax.config.update("jax_compilation_cache_dir", tempfile.mkdtemp(prefix="map-limit-"))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
    kept = fill_mappings(args.leave)
    for k in range(args.programs):
        program = jax.jit(lambda x, k=k: jnp.sin(x) * k + jnp.cumsum(x) ** 2)
        program(jnp.ones(100 + k)).block_until_ready()
        if k % 20 == 0:
            print(f"program {k}: {mapping_count()} mappings", flush=True)
    print(f"all {args.programs} programs compiled; {mapping_count()} mappings ({len(kept)} kept)")


if __name__ == "__main__":
    main()
