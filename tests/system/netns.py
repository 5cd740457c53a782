"""Test hosts on one machine: Linux network namespaces joined by veth links (needs root and iproute2).

``Topology.create()`` builds the three hosts of the multi-host test::

    plant host  ──(robot net 192.0.2.0/24)──  controller host  ──(monitoring net 198.51.100.0/24)──  monitoring host
    192.0.2.1                         192.0.2.2 | 198.51.100.1                                198.51.100.2

No forwarding between the two networks: the monitoring host can reach the controller host only, and
the DDS participants there are bound to the robot-network address, so it has no DDS route at all.
Addresses are from the documentation ranges (RFC 5737) and exist only inside the namespaces.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass, field

ROBOT_NET = {'plant': '192.0.2.1', 'control': '192.0.2.2'}
MONITOR_NET = {'control': '198.51.100.1', 'monitor': '198.51.100.2'}


def unavailable_reason() -> str | None:
    """Why namespaces cannot be made here (None if they can)."""
    if os.geteuid() != 0:
        return 'network namespaces need root'
    if shutil.which('ip') is None:
        return 'iproute2 (`ip`) is not installed'
    probe = f'prprobe{os.getpid()}'
    res = subprocess.run(['ip', 'netns', 'add', probe], capture_output=True, text=True)
    if res.returncode != 0:
        return f'`ip netns add` failed: {res.stderr.strip()}'
    subprocess.run(['ip', 'netns', 'del', probe], capture_output=True)
    return None


def _ip(*args: str) -> None:
    subprocess.run(['ip', *args], check=True, capture_output=True, text=True)


@dataclass
class Topology:
    tag: str
    names: dict[str, str] = field(default_factory=dict)

    @classmethod
    def create(cls, tag: str) -> 'Topology':
        topo = cls(tag, {h: f'pr{tag}{h[:3]}' for h in ('plant', 'control', 'monitor')})
        try:
            for ns in topo.names.values():
                _ip('netns', 'add', ns)
                _ip('-n', ns, 'link', 'set', 'lo', 'up')
            topo._link('plant', 'control', ROBOT_NET, 'r')
            topo._link('control', 'monitor', MONITOR_NET, 'm')
        except subprocess.CalledProcessError:
            topo.destroy()
            raise
        return topo

    def _link(self, a: str, b: str, addresses: dict[str, str], kind: str) -> None:
        ia, ib = self.iface(a, kind), self.iface(b, kind)
        _ip('link', 'add', ia, 'type', 'veth', 'peer', 'name', ib)
        for host, iface in ((a, ia), (b, ib)):
            _ip('link', 'set', iface, 'netns', self.names[host])
            _ip('-n', self.names[host], 'addr', 'add', f'{addresses[host]}/24', 'dev', iface)
            _ip('-n', self.names[host], 'link', 'set', iface, 'up')

    def iface(self, host: str, kind: str) -> str:
        return f'v{kind}{self.tag}{host[:3]}'[:15]

    def prefix(self, host: str) -> list[str]:
        """Command prefix running a program on ``host``."""
        return ['ip', 'netns', 'exec', self.names[host]]

    def set_link(self, host: str, kind: str, up: bool) -> None:
        _ip('-n', self.names[host], 'link', 'set', self.iface(host, kind), 'up' if up else 'down')

    def link_counters(self, host: str, kind: str) -> dict[str, int]:
        """RX/TX bytes of ``host``'s interface on the network ``kind`` ('r' robot, 'm' monitoring)."""
        base = f'/sys/class/net/{self.iface(host, kind)}/statistics'
        out = subprocess.run([*self.prefix(host), 'cat', f'{base}/rx_bytes', f'{base}/tx_bytes'],
                             check=True, capture_output=True, text=True).stdout.split()
        return {'rx_bytes': int(out[0]), 'tx_bytes': int(out[1])}

    def addresses(self, host: str) -> str:
        """`ip -brief addr` of ``host``: its interfaces and addresses."""
        return subprocess.run(['ip', '-n', self.names[host], '-brief', 'addr'], capture_output=True,
                              text=True).stdout

    def destroy(self) -> None:
        for ns in self.names.values():
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)
