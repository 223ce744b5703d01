"""Dask runs equal serial runs for the same seed (a LocalCluster of 2 worker processes)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from motorlab import cluster
from motorlab_analysis.strategy.scenario import scenario
from motorlab_analysis.strategy.study import ChunkResult, run_study, run_task

POLICIES = ["4,3,2,1,5", "nearest_next"]


@pytest.fixture(scope="module")
def client():
    with cluster.client_for(workers=2) as c:
        assert len(c.scheduler_info()["workers"]) == 2
        yield c


def _on(client):
    def run(sc, todo, on_done):
        return cluster.map_ordered(client, run_task, todo, sc, on_done=on_done, numba_threads=1)

    return run


def test_strategy_on_two_workers_equals_the_serial_run(client):
    sc = scenario()
    serial = run_study(sc, 40, seed=11, policy_names=POLICIES, chunk=20)
    done = []
    dask = run_study(sc, 40, seed=11, policy_names=POLICIES, chunk=20, runner=_on(client), on_done=done.append)
    assert len(done) == 4  # 2 policies x 2 chunks, each reported once
    pd.testing.assert_frame_equal(serial.table, dask.table, check_exact=True)
    for p in POLICIES:
        a, b = serial.per_policy[p], dask.per_policy[p]
        for f in ChunkResult.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    other = run_study(sc, 40, seed=12, policy_names=POLICIES, chunk=20)
    assert not serial.table.equals(other.table)  # the seed matters, so equality above means something


def test_sweep_on_two_workers_equals_the_serial_run(client):
    from deathstar import sweeps

    third = np.round(np.arange(0.40, 0.70, 0.01), 10)
    serial = sweeps.fig11(third_shots=third, t_end=3.0)
    dask = sweeps.fig11(third_shots=third, t_end=3.0, client=client, chunk=8)
    np.testing.assert_array_equal(serial.states, dask.states)
    np.testing.assert_array_equal(serial.turns_over_top, dask.turns_over_top)
    second = np.round(np.arange(0.2, 0.5, 0.05), 10)
    m_serial = sweeps.shot_time_map(second, third, t_end=3.0)
    m_dask = sweeps.shot_time_map(second, third, t_end=3.0, client=client, chunk=40)
    for k in ("peak_theta1", "turns_over_top"):
        np.testing.assert_array_equal(m_serial[k], m_dask[k])


def test_an_unreachable_scheduler_is_bad_input():
    from motorlab.errors import BadInput

    with pytest.raises(BadInput, match="--scheduler tcp://127.0.0.1:1"):
        with cluster.client_for(scheduler="tcp://127.0.0.1:1", connect_timeout_s=1.0):
            pass


def test_each_worker_gets_its_share_of_the_cores_for_numba(client, monkeypatch):
    import os

    from deathstar import compiled, sweeps

    share = max((os.cpu_count() or 1) // 2, 1)
    assert cluster.threads_per_worker(client) == share
    pools = client.run(lambda: __import__("numba").config.NUMBA_NUM_THREADS)  # each worker's thread pool
    assert sorted(pools.values()) == [share, share]
    assert client.submit(compiled.use_threads, share, pure=False).result() == share
    seen = []
    real = cluster.map_ordered

    def spy(*args, **kwargs):
        seen.append(kwargs.get("numba_threads"))
        return real(*args, **kwargs)

    monkeypatch.setattr(sweeps.cluster, "map_ordered", spy)
    third = np.round(np.arange(0.40, 0.50, 0.01), 10)
    on_dask = sweeps.fig11(third_shots=third, t_end=2.0, client=client, chunk=5)
    assert seen == [share]  # simulate-sweep's chunks run with the worker's share
    np.testing.assert_array_equal(on_dask.states, sweeps.fig11(third_shots=third, t_end=2.0).states)
