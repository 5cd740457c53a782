"""CPU time of processes and threads from Linux /proc (the launcher's per-node budget and the benches)."""
from __future__ import annotations

import os


def stat_cpu_s(stat_path: str) -> float:
    """utime + stime [s] of a ``/proc/<pid>/stat`` or ``/proc/<pid>/task/<tid>/stat`` file (fields 14 and
    15, counted after the parenthesised command name, which may hold spaces); OSError once it is gone."""
    with open(stat_path) as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def process_cpu_s(pid: int) -> float:
    """CPU time [s] process ``pid`` has used so far, user + system, all its threads."""
    return stat_cpu_s(f'/proc/{pid}/stat')
