"""A sweep killed with SIGKILL keeps its finished cases; --resume gives the uninterrupted table."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq

from sweep_support import ROOT, comparable

KILL_TIMEOUT_S = 90.0


def test_kill_and_resume_equals_an_uninterrupted_run(local_sweep, tiny_spec, tmp_path):
    _, local = local_sweep
    out = tmp_path / 'out'
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(p for p in (str(ROOT / 'src'), os.environ.get('PYTHONPATH'))
                                                        if p)}
    cmd = [sys.executable, '-m', 'piperack.cli.main', 'sweep', str(tiny_spec), '--out', str(out)]
    log = open(tmp_path / 'sweep.log', 'w')
    # Its own process group: SIGKILL takes the sweep and its worker processes down at once, as a crash.
    proc = subprocess.Popen(cmd + ['--workers', '1'], env=env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + KILL_TIMEOUT_S
        while not list((out / 'rows').glob('case-*.parquet')):
            assert proc.poll() is None, (tmp_path / 'sweep.log').read_text()
            assert time.monotonic() < deadline, 'no case finished'
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    kept = list((out / 'rows').glob('case-*.parquet'))
    assert 1 <= len(kept) < 4 and not (out / 'results.parquet').exists()
    done = subprocess.run(cmd + ['--workers', '2', '--resume', '--csv'], env=env, capture_output=True, text=True,
                          timeout=KILL_TIMEOUT_S)
    assert done.returncode == 0, done.stderr
    assert f'{len(kept)} already finished; running {4 - len(kept)}' in done.stderr
    table = pq.read_table(out / 'results.parquet')
    assert comparable(table) == comparable(local.table)
    assert (out / 'results.csv').read_text().count('\n') == 5
