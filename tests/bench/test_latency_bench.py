"""The latency benchmark's parts (piperack.bench.latency_bench): its statistics, the bag's losses and the
variants' overrides (no timing asserted; the benchmark itself runs realtime Case 2 and is not run here)."""
from __future__ import annotations

import math

import numpy as np
import yaml

from piperack import resources
from piperack.bench import latency_bench as lb
from piperack.launch import scenario as scn


def test_distribution_counts_every_finite_sample_once():
    values = np.array([math.nan, 0.2, 0.7, 1.5, 2.5, 4.0, 7.0, 15.0, 40.0])
    d = lb.distribution(values)
    assert d['n'] == 8 and d['min'] == 0.2 and d['max'] == 40.0 and d['median'] == 3.25
    assert sum(d['histogram'].values()) == 8 and d['histogram']['20-inf'] == 1 and d['histogram']['0-0.5'] == 1
    assert lb.distribution(np.array([math.nan])) == {'n': 0}


def test_bag_completeness_reads_the_recorders_own_counts(tmp_path):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': {
        'custom_data': {'messages_lost': '3', 'sequence_gaps': '{"/joint_states": 2, "/clock": 1}'},
        'topics_with_message_count': [{'topic_metadata': {'name': '/plant/truth'}, 'message_count': 4351}]}}))
    got = lb.bag_completeness(tmp_path)
    assert got['messages_lost'] == 3 and got['sequence_gaps'] == 3 and got['truth_messages'] == 4351
    assert 'error' in lb.bag_completeness(tmp_path / 'none')


def test_every_variant_is_a_valid_override_of_case_2():
    base = scn.load_scenario(resources.config_path(lb.SCENARIO))
    names = set()
    for variant in lb.FULL + lb.QUICK:
        built = scn.validate(scn.apply_overrides(base, [*variant.overrides(), 'run.mode=realtime']))
        realtime = built['plant_node']['run'].realtime
        assert (realtime.policy, realtime.lock_memory, realtime.freeze_gc) == (
            variant.policy, variant.lock_memory, variant.freeze_gc)
        names.add(variant.name)
    assert len(names) == len(set(lb.FULL) | set(lb.QUICK))


def test_the_report_row_says_the_slip_and_why_a_run_failed():
    from piperack.bench import report
    base = {'steps': 1275, 'deadline_misses': 498, 'miss_share': 498 / 1275, 'period_late_ms': {'p99': 12.8},
            'command_wait_ms': {'p99': 14.4}, 'force_rmse_N': {'3': 0.38}, 'constraint_violations': 0,
            'min_obstacle_distance_m': 0.032, 'lost': {'bag': 0, 'record_truth': 0}, 'cpu_ms_per_step': {}}
    variants = {'ok': {**base, 'exit': 0, 'schedule_slip_s': 1.5},
                'failed': {**base, 'exit': 1, 'run_error': 'mpc_node died (exit -9)', 'schedule_slip_s': None}}
    lines = report._latency_variants({'latency': {'duration_s': 43.5, 'variants': variants, 'machine': {}}})
    rows = {line.split(' | ')[0].strip('| '): line for line in lines if line.startswith(('| ok', '| failed'))}
    assert 'slip [s]' in next(line for line in lines if line.startswith('| variant'))
    assert ' 1.5 ' in rows['ok'] and 'exit' not in rows['ok']
    assert 'exit 1: mpc_node died (exit -9)' in rows['failed'] and '| - |' in rows['failed']
