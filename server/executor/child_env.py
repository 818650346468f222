"""Imported first by the local executor's forkserver, before numpy: one BLAS/OpenMP thread
per job process, as Dask's nanny sets for its workers (`OMP_NUM_THREADS`,
`MKL_NUM_THREADS`, `OPENBLAS_NUM_THREADS` = 1). With one job per core, more threads per
process only oversubscribe the cores. Values already set in the environment are kept.

Only the forkserver imports this module; the server's own environment is not touched.
"""

import os

for _name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
