"""Pin BLAS to one thread before numpy is imported: only ``os.environ`` is touched, nothing is imported.

Each service package's ``__init__.py`` calls :func:`limit_blas_threads` first, so both the console
scripts (``place-sim-worker`` imports ``placectl.sim_worker.service``) and ``python -m
placectl.<service>.service`` pin before any module of theirs can import numpy (3-6x slowdowns were
measured with BLAS threads on 2-core machines). A variable already set (even to another number) is
kept: the operator's choice wins.
"""

from __future__ import annotations

import os
import sys
from collections.abc import MutableMapping

BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")


def limit_blas_threads(environ: MutableMapping[str, str] = os.environ, loaded: bool | None = None) -> None:
    """Set each of BLAS_THREAD_VARS to 1 unless given; a no-op once numpy is loaded (too late to matter).

    ``loaded`` overrides the check of ``sys.modules`` (for tests)."""
    if ("numpy" in sys.modules) if loaded is None else loaded:
        return
    for name in BLAS_THREAD_VARS:
        if not environ.get(name, "").strip():
            environ[name] = "1"
