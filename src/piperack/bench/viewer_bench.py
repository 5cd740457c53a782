"""CPU of the viewer's output per control step, this tree beside a reference tree in the same run.

    PIPERACK_REFERENCE_TREE=/path/to/an/older/checkout python -m piperack.bench.viewer_bench [--quick]

Each figure is measured for every tree (this one, and the reference when the variable names one: a
checkout or an extracted ``git archive`` of src/, config/, urdf/ and package.xml) in child processes
running that tree's sources, alternately, through the API both trees have:

- ``recorder_ms_per_step``: ``piperack.bag.viewer.BagViewer`` fed every message of the synthetic run
  (piperack.bag.synthetic: every contract topic at 100 Hz, as the recorder's callback feeds it), writing
  its topics into a ``BagRecorder``: the thread CPU of the feed calls per control step (one joint
  state), the median of the repeats; ``stream_ms_per_step`` the same without the bag writes
  (``ViewerStream.feed`` alone).  In-process, pure Python: no middleware.
- ``foxglove_ms_per_step`` (not with ``--no-ros``; ``--ros-only``: this figure only): ``foxglove_node``
  as a process (that tree's sources), fed by this tree's synthetic publisher at 1x (100 control steps
  per second of wall time, every topic of the contract, /clock included) in ROS domain ``DOMAIN``
  (localhost only), with one WebSocket client here subscribed to every channel it advertises; the
  node's process CPU (user + system, all threads, /proc) over the publishing (its first second and
  last half second left out), divided by the steps published in that window.  Also the messages per
  second the client received (``client_msgs_per_s``), and of them the /tf updates (``tf_updates_per_s``:
  at most ``rate_hz``, 30, per second of wall time by design).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from piperack import resources
from piperack.bench.timing import machine
from piperack.runtime.dds import local_dds_environment
from piperack.runtime.procfs import process_cpu_s
from piperack.viz.ws_client import FoxgloveWsClient

DOMAIN = 84
RECORDER_CHILD = r'''
import json, sys, tempfile, time
from pathlib import Path
from piperack.bag import synthetic
from piperack.bag.recorder import BagRecorder
from piperack.bag.viewer import BagViewer, viewer_stream
duration, repeats = float(sys.argv[1]), int(sys.argv[2])
messages = synthetic.serialized(synthetic.synthetic_run(duration_s=duration, slow_every=1))
steps = sum(1 for m in messages if m[1] == '/joint_states')
relative = [(t, topic.lstrip('/'), data) for t, topic, _, data in messages]
out = {'steps': steps, 'recorder_ms_per_step': [], 'stream_ms_per_step': []}
clock = time.thread_time
with tempfile.TemporaryDirectory() as tmp:
    for r in range(repeats):
        recorder = BagRecorder(Path(tmp) / f'bag{r}')
        viewer = BagViewer(recorder, viewer_stream())
        feed = viewer.feed
        t0 = clock()
        for t, topic, _, data in messages:
            feed(topic, data, stamp_ns=t)
        out['recorder_ms_per_step'].append(1e3 * (clock() - t0) / steps)
        recorder.close()
        stream = viewer_stream()
        feed = stream.feed
        t0 = clock()
        for _, topic, data in relative:
            feed(topic, data)
        out['stream_ms_per_step'].append(1e3 * (clock() - t0) / steps)
print(json.dumps(out))
'''


def _env(tree: Path, **extra: str) -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(tree / 'src'), **extra)


def recorder_cost(tree: Path, duration: float, repeats: int) -> dict:
    """One child process of ``tree``: the recorder's viewer cost per step, each repeat."""
    proc = subprocess.run([sys.executable, '-c', RECORDER_CHILD, str(duration), str(repeats)], env=_env(tree),
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f'{tree}: recorder child failed: {proc.stderr[-800:]}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def foxglove_cost(tree: Path, duration: float, workdir: Path, domain: int) -> dict:
    """foxglove_node of ``tree`` with one client, fed by the synthetic publisher at 1x (module docstring)."""
    env = _env(tree, **local_dds_environment(), ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')
    log = workdir / f'foxglove-{tree.name}-{domain}.log'
    report = workdir / f'sent-{tree.name}-{domain}.json'
    procs: list[subprocess.Popen] = []
    client: FoxgloveWsClient | None = None
    try:
        with log.open('w') as out:
            node = subprocess.Popen([sys.executable, '-m', 'piperack.nodes.foxglove_node', '--ros-args',
                                     '-p', 'port:=0'], env=env, stdout=out, stderr=subprocess.STDOUT)
        procs.append(node)
        deadline = time.monotonic() + 60
        while not (found := re.search(r'ws://127\.0\.0\.1:(\d+)', log.read_text())):
            if time.monotonic() > deadline or node.poll() is not None:
                raise RuntimeError(f'{tree}: no Foxglove server: {log.read_text()[-800:]}')
            time.sleep(0.05)
        client = FoxgloveWsClient(int(found.group(1)))
        client.start()
        if not client.subscribed.wait(30):
            raise RuntimeError(f'{tree}: the client did not subscribe ({client.error!r})')
        samples: list[tuple[int, float]] = []
        pub = subprocess.Popen([sys.executable, '-m', 'piperack.bag.synthetic_publisher', '--duration',
                                str(duration), '--speed', '1', '--every', '1', '--wait-subscribers', '0',
                                '--report', str(report)], env=_env(resources.share_dir(), **{
                                    k: env[k] for k in ('ROS_DOMAIN_ID', *local_dds_environment())}),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        procs.append(pub)
        while pub.poll() is None:
            samples.append((time.time_ns(), process_cpu_s(node.pid)))
            time.sleep(0.05)
        if pub.returncode != 0:
            raise RuntimeError(f'{tree}: the synthetic publisher failed')
    finally:
        if client is not None:
            client.stop.set()
            client.join(timeout=5)
        for p in procs:
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=10)
    clocks = [w for _, w in json.loads(report.read_text())['clock_wall_ns']]
    start, end = clocks[0] + 1_000_000_000, clocks[-1] - 500_000_000
    inside = [(w, c) for w, c in samples if start <= w <= end]
    (w0, c0), (w1, c1) = inside[0], inside[-1]
    steps = sum(1 for w in clocks if w0 <= w <= w1)
    window = [r for r in client.received if w0 * 1e-9 <= r.wall_s <= w1 * 1e-9]
    tf = [r for r in window if r.channel['topic'] == '/tf']
    return {'foxglove_ms_per_step': 1e3 * (c1 - c0) / steps, 'steps': steps,
            'client_msgs_per_s': len(window) / ((w1 - w0) * 1e-9),
            'tf_updates_per_s': len(tf) / ((w1 - w0) * 1e-9)}


def run(quick: bool = False, ros: bool = True, in_process: bool = True) -> dict:
    trees = {'this': resources.share_dir()}
    reference = os.environ.get('PIPERACK_REFERENCE_TREE')
    if reference:
        trees['reference'] = Path(reference).resolve()
    rounds = 2 if quick else 3
    duration, repeats = (2.0, 3) if quick else (3.0, 5)
    raw: dict[str, dict[str, list[float]]] = {k: {} for k in trees}
    for _ in range(rounds if in_process else 0):   # alternately: a change of the machine's load falls on both
        for key, tree in trees.items():
            for name, values in recorder_cost(tree, duration, repeats).items():
                if name != 'steps':
                    raw[key].setdefault(name, []).extend(values)
    if ros:
        with tempfile.TemporaryDirectory(prefix='viewer_bench_') as tmp:
            for i in range(1 if quick else 2):
                for j, (key, tree) in enumerate(trees.items()):
                    got = foxglove_cost(tree, 6.0 if quick else 10.0, Path(tmp), DOMAIN + j)
                    for name, value in got.items():
                        if name != 'steps':
                            raw[key].setdefault(name, []).append(value)
    out: dict = {'machine': machine(), 'trees': {}}
    for key, figures in raw.items():
        out['trees'][key] = {'tree': str(trees[key]), **{name: statistics.median(v) for name, v in figures.items()},
                             'samples': figures}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='viewer_bench', description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer repeats')
    parser.add_argument('--no-ros', action='store_true', help='the in-process figures only (no foxglove_node)')
    parser.add_argument('--ros-only', action='store_true', help='the foxglove_node figures only')
    parser.add_argument('--out', type=Path, help='also write the JSON here')
    args = parser.parse_args(argv)
    result = run(args.quick, ros=not args.no_ros, in_process=not args.ros_only)
    text = json.dumps(result, indent=2)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + '\n')
    print(text)
    names = sorted({n for t in result['trees'].values() for n in t if n.endswith(('_per_step', '_per_s'))})
    print(f'{"figure":<24}' + ''.join(f'{k:>14}' for k in result['trees']), file=sys.stderr)
    for name in names:
        print(f'{name:<24}' + ''.join(f'{t.get(name, float("nan")):>14.3f}' for t in result['trees'].values()),
              file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
