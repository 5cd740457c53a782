"""Deployment description (ROS 2 parameter YAML, block ``/**: deployment``) and the DDS environment of a host.

The ROS 2 graph spans the robot network only: every participant is bound (Fast DDS interface
whitelist) to its host's robot-network address, uses UDPv4 only (no shared memory, so two hosts on one
machine — containers, network namespaces — still talk over the network), and finds the other robot hosts
through ``ROS_STATIC_PEERS`` (unicast discovery, no multicast needed across routers).  Monitoring hosts are
not part of the DDS graph at all: they reach telemetry through Zenoh only.

The profile is piperack.runtime.dds's, bound to the host's address (its discovery period included).
"""
from __future__ import annotations

import ipaddress
from dataclasses import dataclass, field
from pathlib import Path

from piperack.core import config
from piperack.runtime.dds import fastdds_profile, profile_environment

KNOWN_NODES = ('plant_node', 'mpc_node', 'arm_controller_node', 'planner_node', 'zenoh_bridge_node',
               'recorder_node')


@dataclass(frozen=True)
class HostSpec:
    """One computer of the robot network: its address there and the nodes it runs."""

    address: str
    nodes: tuple[str, ...] = ()

    def validate(self) -> None:
        try:
            ipaddress.IPv4Address(self.address)
        except ValueError as exc:
            raise ValueError(f'address: {self.address!r} is not an IPv4 address') from exc
        unknown = sorted(set(self.nodes) - set(KNOWN_NODES))
        if unknown:
            raise ValueError(f'nodes: unknown node(s) {unknown}; known: {list(KNOWN_NODES)}')


@dataclass(frozen=True)
class Deployment:
    domain_id: int
    hosts: dict[str, HostSpec] = field(default_factory=dict)

    def validate(self) -> None:
        if not 0 <= self.domain_id <= 101:
            raise ValueError(f'domain_id: must be in 0..101, got {self.domain_id}')
        if not self.hosts:
            raise ValueError('hosts: at least one host is required')
        seen: dict[str, str] = {}
        for name, host in self.hosts.items():
            for node in host.nodes:
                if node in seen:
                    raise ValueError(f'hosts.{name}.nodes: {node} is already placed on {seen[node]}')
                seen[node] = name
        addresses = [h.address for h in self.hosts.values()]
        if len(set(addresses)) != len(addresses):
            raise ValueError(f'hosts: addresses must be distinct, got {addresses}')

    def host_of(self, node: str) -> str:
        for name, host in self.hosts.items():
            if node in host.nodes:
                return name
        raise KeyError(f'node {node} is not placed on any host of the deployment')

    def peers_of(self, host: str) -> list[str]:
        """Robot-network addresses of the other hosts (the static DDS peers of ``host``)."""
        self._check_host(host)
        return [h.address for n, h in self.hosts.items() if n != host]

    def _check_host(self, host: str) -> None:
        if host not in self.hosts:
            raise KeyError(f'unknown host {host!r}; the deployment has {sorted(self.hosts)}')


def load_deployment(path: str | Path) -> Deployment:
    """Read ``/**: ros__parameters: deployment:`` from a parameter file, strictly."""
    return config.load(Deployment, path, config.SHARED_NODE, section='deployment')


def dds_environment(deployment: Deployment, host: str, workdir: Path) -> dict[str, str]:
    """Environment variables for the processes of ``host``; writes the Fast DDS profile into ``workdir``."""
    deployment._check_host(host)
    workdir.mkdir(parents=True, exist_ok=True)
    profile = workdir / f'fastdds_{host}.xml'
    profile.write_text(fastdds_profile(deployment.hosts[host].address))
    return {
        'ROS_DOMAIN_ID': str(deployment.domain_id),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
        'ROS_STATIC_PEERS': ';'.join(deployment.peers_of(host)),
        **profile_environment(profile),
        'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
    }
