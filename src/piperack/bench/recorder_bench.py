"""Benchmark of the recorder: sustained message rate of recorder_node over DDS vs rosbags in-process.

References measured in the same run, on the same synthetic messages (piperack.bag.synthetic, every
contract topic at 100 Hz, ~0.4 kB mean): rosbags' plain ``Writer`` in-process (no checkpoints), and
:class:`~piperack.bag.recorder.BagRecorder` in-process, with its 0.5 s (sim) checkpoints — in-process
the sim time races, so that is a checkpoint every few ms — and with one checkpoint only; their
difference gives the cost of one checkpoint (twice a second in a live run).
recorder_node is then fed by the synthetic publisher in another process at 1x, 5x, ... the contract's
rates; for each speed it reports messages sent, recorded and lost and the rate sustained, i.e.
recorded / publishing wall time when nothing was lost.  ROS domain 90, localhost discovery.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import yaml

from piperack.bench.timing import bench_main, machine
from piperack.runtime.dds import local_dds_environment

DOMAIN_ID = 90


def _in_process_rates(messages, repeats: int) -> dict[str, float]:
    from rosbags.rosbag2 import StoragePlugin, Writer

    from piperack.bag.recorder import TYPESTORE, BagRecorder
    out: dict[str, list[float]] = {'rosbags_writer_msgs_per_s': [], 'bag_recorder_msgs_per_s': [],
                                   'bag_recorder_one_checkpoint_msgs_per_s': [], 'checkpoint_ms': []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            t0 = time.perf_counter()
            writer = Writer(Path(tmp) / f'w{r}', version=9, storage_plugin=StoragePlugin.MCAP)
            writer.open()
            conns = {}
            for stamp, topic, typ, data in messages:
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, typ, typestore=TYPESTORE)
                writer.write(conns[topic], stamp, data)
            writer.close()
            out['rosbags_writer_msgs_per_s'].append(len(messages) / (time.perf_counter() - t0))
            elapsed = {}
            for name, period in (('bag_recorder_msgs_per_s', None),
                                 ('bag_recorder_one_checkpoint_msgs_per_s', 2 ** 62)):
                t0 = time.perf_counter()
                kw = {} if period is None else {'checkpoint_period_ns': period}
                with BagRecorder(Path(tmp) / f'{name}{r}', **kw) as rec:
                    for _, topic, typ, data in messages:
                        rec.add_topic(topic, typ)
                        rec.write(topic, data)
                elapsed[name] = (time.perf_counter() - t0, rec.checkpoints)
                out[name].append(len(messages) / elapsed[name][0])
            (t_all, n_all), (t_one, n_one) = elapsed.values()
            out['checkpoint_ms'].append(1e3 * (t_all - t_one) / max(1, n_all - n_one))
    return {k: float(sorted(v)[len(v) // 2]) for k, v in out.items()}


def _node_run(speed: float, duration: float, tmp: Path) -> dict[str, object]:
    from rosbags.highlevel import AnyReader
    env = dict(os.environ, **local_dds_environment(), ROS_DOMAIN_ID=str(DOMAIN_ID))
    bag, report = tmp / f'bag_{speed:g}', tmp / f'sent_{speed:g}.json'
    procs = []
    try:
        rec = subprocess.Popen([sys.executable, '-m', 'piperack.nodes.recorder_node', '--ros-args', '-p',
                                f'bag_path:={bag}', '-p', 'discovery_period_s:=0.2'], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        procs.append(rec)
        pub = subprocess.Popen([sys.executable, '-m', 'piperack.bag.synthetic_publisher', '--duration',
                                str(duration), '--speed', str(speed), '--every', '1', '--report', str(report)],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        procs.append(pub)
        if pub.wait(timeout=120) != 0:
            return {'speed': speed, 'error': 'publisher failed'}
        time.sleep(1.0)
        rec.send_signal(signal.SIGINT)
        rec.wait(timeout=30)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)
    sent = json.loads(report.read_text())
    with AnyReader([bag]) as reader:
        recorded = Counter({c.topic: c.msgcount for c in reader.connections})
    custom = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']['custom_data']
    counted = int(custom['messages_lost']) + sum(json.loads(custom['sequence_gaps']).values())
    total_sent = sum(v for k, v in sent['counts'].items() if k != '/diagnostics')
    total_rec = sum(v for k, v in recorded.items() if k != '/diagnostics')
    return {'speed': speed, 'sent': total_sent, 'recorded': total_rec, 'lost': total_sent - total_rec,
            'drops_counted_by_node': counted,
            'publish_wall_s': sent['wall_s'], 'offered_msgs_per_s': total_sent / sent['wall_s'],
            'sustained_msgs_per_s': total_rec / sent['wall_s'] if total_rec == total_sent else None}


def run(quick: bool = False) -> dict:
    from piperack.bag import synthetic
    messages = synthetic.serialized(synthetic.synthetic_run(duration_s=2.0 if quick else 5.0, slow_every=1))
    result: dict[str, object] = {'benchmark': 'recorder', 'messages': len(messages),
                                 'mean_bytes': sum(len(m[3]) for m in messages) / len(messages)}
    result.update(_in_process_rates(messages, 3 if quick else 5))
    speeds = (1.0, 4.0) if quick else (1.0, 4.0, 8.0, 16.0)
    with tempfile.TemporaryDirectory() as tmp:
        runs = [_node_run(s, 3.0 * s, Path(tmp)) for s in speeds]
    result['node_runs'] = runs
    kept_up = [r['sustained_msgs_per_s'] for r in runs if r.get('sustained_msgs_per_s')]
    result['node_sustained_msgs_per_s'] = max(kept_up) if kept_up else None
    if kept_up:
        result['node_vs_rosbags_writer'] = max(kept_up) / result['rosbags_writer_msgs_per_s']
    result['machine'] = machine()
    return result


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'piperack bench recorder', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
