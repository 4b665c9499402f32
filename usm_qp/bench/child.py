"""``python -m usm_qp.bench.child JOB ROW``: run one pickled bench job, pickle its row.

The process a Dask worker starts for each run (:func:`usm_qp.bench.cluster.run_in_subprocess`).
It makes a few untimed ticks of the run first (its kernels load then, not in its
figures), exits when its parent does (a worker that dies takes its runs with it) and
writes the row atomically, so a row file that exists is complete.
"""

from __future__ import annotations

import os
import pickle
import sys
import threading
import time
from pathlib import Path


def _exit_with_parent(poll_s: float = 1.0) -> None:
    parent = os.getppid()

    def watch():
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent:
                os._exit(3)

    threading.Thread(target=watch, daemon=True).start()


def main(argv: list[str]) -> int:
    """Run the job in ``argv[0]`` and write its row to ``argv[1]``."""
    from usm_qp.bench.jobs import run_job

    job_path, row_path = (Path(a) for a in argv)
    _exit_with_parent()
    row = run_job(pickle.loads(job_path.read_bytes()), warm_up=True)
    partial = row_path.with_suffix(".partial")
    partial.write_bytes(pickle.dumps(row))
    os.replace(partial, row_path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
