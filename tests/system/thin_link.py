"""A thin link between two test hosts (network namespaces; needs root and iproute2), and its monitor.

``ThinLink.create()`` builds::

    robots host 203.0.113.1  ──veth, tbf 2 Mbit/s each way──  203.0.113.2 monitor host
                                                               link_relay: 80 ms one way, 1 % loss

The rate is the kernel's (``tbf`` on both ends of the veth).  This kernel has no ``sch_netem``, so the
delay and the loss are the monitor host's userspace relay (:mod:`link_relay`): the robots' router
connects to the relay, which forwards to the monitor's router.  Addresses are RFC 5737's TEST-NET-3
and exist only inside the namespaces.

``python tests/system/thin_link.py --connect ENDPOINT KEY...`` is the monitor: a plain Zenoh client
subscribing to the keys, printing one JSON line per sample (``key``, ``pub`` = the sample's zenoh
timestamp [s since the epoch], ``arr`` = arrival on this host's clock [s], ``bytes``; a
diagnostic_msgs/DiagnosticArray also gives ``stamp`` = its header stamp [s] and ``statuses``) and per
liveliness token (``token``), until SIGTERM.
"""
from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field

from netns import _ip, unavailable_reason

ADDRESSES = {'robots': '203.0.113.1', 'monitor': '203.0.113.2'}
RATE = '2mbit'
TBF_BURST = '8kb'  # >= rate / kernel HZ, a few segments
TBF_LATENCY = '100ms'  # what tbf may queue before dropping: the link's buffer (25 KB at 2 Mbit/s)

__all__ = ['ADDRESSES', 'ThinLink', 'unavailable_reason']


@dataclass
class ThinLink:
    tag: str
    names: dict[str, str] = field(default_factory=dict)

    @classmethod
    def create(cls, tag: str) -> ThinLink:
        link = cls(tag, {h: f'pr{tag}{h[:3]}' for h in ADDRESSES})
        try:
            for ns in link.names.values():
                _ip('netns', 'add', ns)
                _ip('-n', ns, 'link', 'set', 'lo', 'up')
            a, b = (link.iface(h) for h in ADDRESSES)
            _ip('link', 'add', a, 'type', 'veth', 'peer', 'name', b)
            for host, address in ADDRESSES.items():
                ns, iface = link.names[host], link.iface(host)
                _ip('link', 'set', iface, 'netns', ns)
                _ip('-n', ns, 'addr', 'add', f'{address}/24', 'dev', iface)
                _ip('-n', ns, 'link', 'set', iface, 'up')
                subprocess.run(['tc', '-n', ns, 'qdisc', 'add', 'dev', iface, 'root', 'tbf', 'rate', RATE,
                                'burst', TBF_BURST, 'latency', TBF_LATENCY], check=True, capture_output=True)
        except subprocess.CalledProcessError as exc:
            link.destroy()
            raise RuntimeError(f'thin link: {" ".join(exc.cmd)} failed: {exc.stderr}') from None
        return link

    def iface(self, host: str) -> str:
        return f'vt{self.tag}{host[:3]}'[:15]

    def prefix(self, host: str) -> list[str]:
        """Command prefix running a program on ``host``."""
        return ['ip', 'netns', 'exec', self.names[host]]

    def qdisc(self, host: str) -> str:
        """``tc -s qdisc`` of ``host``'s link: bytes sent, drops, overlimits of its tbf."""
        return subprocess.run(['tc', '-n', self.names[host], '-s', 'qdisc', 'show', 'dev', self.iface(host)],
                              capture_output=True, text=True).stdout

    def destroy(self) -> None:
        for ns in self.names.values():
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)


# ------------------------------------------------------------------------------------------ monitor
def monitor(endpoint: str, keys: list[str]) -> int:
    from rosbags.typesys import Stores, get_typestore

    from piperack.bridge.session import open_session, session_config

    typestore = get_typestore(Stores.ROS2_JAZZY)
    session = open_session(session_config('client', (), (endpoint,), connect_timeout=30.0))
    lock = threading.Lock()

    def emit(record: dict[str, object]) -> None:
        line = json.dumps(record)
        with lock:
            print(line, flush=True)

    def on_sample(sample) -> None:
        arrival = time.time()
        key, raw = str(sample.key_expr), sample.payload.to_bytes()
        record: dict[str, object] = {'key': key, 'pub': sample.timestamp.get_time().timestamp(),
                                     'arr': arrival, 'bytes': len(raw)}
        if key.endswith('/diagnostics'):
            msg = typestore.deserialize_cdr(raw, 'diagnostic_msgs/msg/DiagnosticArray')
            record['stamp'] = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            record['statuses'] = {s.name: {kv.key: kv.value for kv in s.values} for s in msg.status}
        emit(record)

    def on_token(sample) -> None:
        emit({'token': str(sample.key_expr), 'kind': str(sample.kind)})

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    handles = [session.declare_subscriber(k, on_sample) for k in keys]
    handles.append(session.liveliness().declare_subscriber('@/*/@ros2_lv', on_token, history=True))
    emit({'ready': str(session.zid())})
    stop.wait()
    for handle in handles:
        handle.undeclare()
    session.close()
    return 0


if __name__ == '__main__':
    parser = argparse.ArgumentParser(description='the thin-link monitor: JSON lines of what arrives')
    parser.add_argument('--connect', required=True, metavar='ENDPOINT')
    parser.add_argument('keys', nargs='+', metavar='KEY')
    args = parser.parse_args()
    sys.exit(monitor(args.connect, args.keys))
