"""Restarting a node that dies mid-run (``piperack run --restart NODE``).

A node named with ``--restart`` (the MPC, the arm controller, the planner, the bridge) that dies once
sim time has started is started again instead of failing the run (same parameter file, same ROS
domain; its log so far rotated to ``logs/<node>.<n>.log``), at most RESTART_LIMIT times per node; each
restart is said and listed in summary.json ``restarts``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from piperack import interface
from piperack.core.config import ConfigError
from piperack.launch.supervisor import Supervisor, describe_exit, write_nodes

# Nodes whose restart mid-run continues the run: the controllers rebuild their state from the next
# measurement, the planner re-publishes the same (deterministic) plan, the bridge holds no state.  The
# plant owns sim time and the physics, the recorder its bag: their restart would not continue the run.
RESTARTABLE = (interface.MPC, interface.ARM, interface.PLANNER, interface.BRIDGE)
RESTART_LIMIT = 3  # restarts of one node per run: a node dying again and again is a failure


@dataclass
class Restarter:
    """The nodes of ``--restart``: start a dead one again with the same module, parameter file and
    environment (so the same ROS domain), in its place in the start order."""

    supervisor: Supervisor
    params_file: Path
    nodes: frozenset[str]
    say: Callable[[str], None]
    events: list[dict[str, Any]] = field(default_factory=list)

    def count(self, name: str) -> int:
        return sum(e['node'] == name for e in self.events)

    def restart(self, proc, sim_t: float | None) -> bool:
        """Start ``proc``'s node again; False when it is not restartable (or its limit is reached)."""
        if proc.name not in self.nodes or self.count(proc.name) >= RESTART_LIMIT:
            return False
        n = self.count(proc.name) + 1
        proc.log.close()
        rotated = proc.log_path.with_name(f'{proc.name}.{n}.log')
        proc.log_path.rename(rotated)
        processes = self.supervisor.processes
        index = processes.index(proc)
        new = self.supervisor.start(proc.name, interface.NODE_MODULES[proc.name], self.params_file)
        processes.remove(new)
        processes[index] = new
        self.events.append({'node': proc.name, 'exit': describe_exit(proc.returncode),
                            'sim_time_s': sim_t, 'old_log': str(rotated), 'pid': new.popen.pid})
        at = f'{sim_t:.2f} s' if sim_t is not None else '-'
        self.say(f'node "{proc.name}" died ({describe_exit(proc.returncode)}) at sim time {at}: restarted '
                 f'(restart {n} of at most {RESTART_LIMIT}, pid {new.popen.pid}; its log so far: {rotated.name})')
        write_nodes(self.supervisor, self.supervisor.run_dir, self.events)
        return True


def check_restart(names: tuple[str, ...], nodes: list[str]) -> frozenset[str]:
    """The nodes of ``--restart``: each a node of the run and restartable (ConfigError otherwise)."""
    for name in names:
        if name not in RESTARTABLE:
            raise ConfigError(f'--restart {name}: only {", ".join(RESTARTABLE)} can be restarted mid-run '
                              f'(the plant owns sim time, the recorder its bag)')
        if name not in nodes:
            raise ConfigError(f'--restart {name}: not a node of this run (nodes: {", ".join(nodes)})')
    return frozenset(names)
