"""``python -m replicate.all [key=value ...]``: regenerate every figure and table."""

import os

#: The main job's numerical libraries use one thread per process, unless the user set their own:
#: its processes (this one and a worker per core) share the cores, and threads of processes
#: sharing cores waiting on one another (OpenBLAS's spin) cost more than they save. Set before
#: numpy loads, here and so in the workers; the numbers do not depend on it.
ONE_THREAD = dict.fromkeys(("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"), "1")

if __name__ == "__main__":
    for key, value in ONE_THREAD.items():
        os.environ.setdefault(key, value)
    from replicate.__main__ import launch

    launch("replicate.main_job", "main_all")
