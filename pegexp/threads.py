"""One BLAS thread per process, for runs whose parallelism is processes.

Trials run in parallel processes, one per core, and their linear algebra is on 6 x 6 and
12 x 12 matrices: BLAS threads of their own would only contend with the other workers for
the cores (and idle OpenBLAS threads spin). Without numpy imported here, so that it can be
called before numpy is.
"""

from __future__ import annotations

import os

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread() -> None:
    """Ask for one BLAS thread in this process (if numpy is not imported yet) and in the
    processes it starts (forked, spawned, a Dask LocalCluster's workers). A setting already
    in the environment is left alone."""
    for var in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(var, "1")
