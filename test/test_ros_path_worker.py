"""The path worker process runs on the CPUs it is given (off the 1 ms loop's CPU)."""
import os

import pytest

from predictive_ik.config import load_config
from predictive_ik.ros.ik_node import worker_cpus
from predictive_ik.ros.path_worker import PathWorker, PROCESS


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason='needs two CPUs')
def test_worker_process_runs_on_the_given_cpus():
    cpu = min(os.sched_getaffinity(0))
    worker = PathWorker(load_config().robot, PROCESS, cpus=(cpu,))
    try:
        assert worker._pool.submit(os.sched_getaffinity, 0).result(timeout=60) == {cpu}
    finally:
        worker.shutdown()


def test_worker_cpus_are_the_others():
    mine = os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {min(mine)})
        assert set(worker_cpus()) == set(range(os.cpu_count())) - {min(mine)}
    finally:
        os.sched_setaffinity(0, mine)
    if mine == set(range(os.cpu_count())):
        assert worker_cpus() == ()
