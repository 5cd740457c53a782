"""The same sweep through a real Dask cluster: a scheduler and 2 workers as separate processes."""
from __future__ import annotations

from piperack.sweep.loopback import loopback_cluster
from piperack.sweep.runner import run_sweep
from piperack.sweep.spec import load_spec

from sweep_support import comparable


def test_a_cluster_gives_the_local_table(local_sweep, tiny_spec, tmp_path):
    _, local = local_sweep
    with loopback_cluster(tmp_path / 'cluster') as address:
        assert address.startswith('tcp://127.0.0.1:') and not address.endswith(':8786')
        result = run_sweep(load_spec(tiny_spec, check=False), tmp_path / 'out', address=address)
    workers = {r['worker'] for r in result.table.to_pylist()}
    assert comparable(result.table) == comparable(local.table)
    assert len(workers) == 2     # both workers ran cases
