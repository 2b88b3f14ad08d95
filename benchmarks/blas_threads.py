"""Pin BLAS threads before numpy is imported, from the --blas-threads flag (shared by the benchmarks).

On the 2-core CI machine OpenBLAS's default threading made the small matrix work here 3-10x slower
and the figures unstable, so every benchmark runs with one BLAS thread unless told otherwise
(``--blas-threads 0`` keeps the library's default). Import this module before numpy.
"""

from __future__ import annotations

import os

BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def blas_threads_from_argv(argv: list[str]) -> int:
    """--blas-threads N from the command line, read before numpy is imported (default 1)."""
    for i, arg in enumerate(argv):
        value = arg.split("=", 1)[1] if arg.startswith("--blas-threads=") else None
        if arg == "--blas-threads" and i + 1 < len(argv):
            value = argv[i + 1]
        if value is not None:
            try:
                return max(0, int(value))
            except ValueError:
                return 1  # argparse reports the bad value
    return 1


def pin(argv: list[str], is_main: bool) -> int:
    """Set the BLAS thread variables for a script run as __main__; returns the thread count (0: untouched)."""
    if not is_main:
        return 0  # imported, or a spawned worker: the environment is the parent's; leave it alone
    threads = blas_threads_from_argv(argv)
    if threads > 0:
        for var in BLAS_THREAD_VARS:
            os.environ[var] = str(threads)
    return threads
