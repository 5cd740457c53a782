"""The CPU-budget benchmark's parts that need no run: the /proc reading and its report section."""
from __future__ import annotations

import os

from piperack.bench import cpu_budget_bench, report


def test_process_cpu_reads_this_process_and_names_only_piperack_processes():
    name, cpu = cpu_budget_bench._process_cpu(os.getpid())
    assert name is None and cpu > 0.0
    assert os.getpid() in cpu_budget_bench._descendants(os.getppid())


def test_report_section_gives_every_process_and_the_ratio_to_the_reference():
    trees = {'this': {'commit': 'aaa1111', 'cpu_ms_per_step': {'plant_node': 7.0, 'mpc_node': 3.0, 'total': 10.0},
                      'long_run_real_time_factor': 1.0},
             'reference': {'commit': 'bbb2222', 'cpu_ms_per_step': {'plant_node': 14.0, 'mpc_node': 18.0,
                                                                 'total': 32.0},
                           'long_run_real_time_factor': 0.44}}
    text = '\n'.join(report._cpu_budget({'cpu_budget': {'trees': trees, 'durations_s': [4.0, 16.0]}}))
    assert '| mpc_node | 3 | 18 | 6.00 |' in text
    assert '| total | 10 | 32 | 3.20 |' in text
    assert '`reference` = commit bbb2222' in text
    assert 'not run' in '\n'.join(report._cpu_budget({}))
