"""The launcher's summary table: one force-RMSE row per force level the run held."""
from piperack.launch import report


def force_rows(summary):
    return [line for line in report.table(summary).splitlines() if line.startswith('force RMSE')]


def test_one_row_per_level_of_the_scenario():
    rows = force_rows({'force_rmse_N': {'2': 0.04, '5': 0.05, '8.25': 0.061}})
    assert len(rows) == 3
    for row, level, value in zip(rows, ('2', '5', '8.25'), ('0.04', '0.05', '0.061')):
        assert row.split()[:7] == ['force', 'RMSE', 'on', 'the', "scenario's", level, 'N']
        assert f' {value} ' in row and 'tracked (Fig. 9)' in row and row.endswith('< 0.3')


def test_paper_levels_keep_their_rows_and_a_run_without_levels_keeps_one():
    rows = force_rows({'force_rmse_N': {'3': 0.041, '6': 0.0397, '9': 0.0428}})
    assert len(rows) == 3
    for row, level, value in zip(rows, ('3', '6', '9'), ('0.041', '0.0397', '0.0428')):
        assert f"force RMSE on the scenario's {level} N level [N]" in row and f' {value} ' in row
    (row,) = force_rows({'force_rmse_N': {}})
    assert 'none held' in row and 'tracked (Fig. 9)' in row


def test_the_realtime_verdict_counts_misses_and_the_time_lost_behind_the_wall_clock():
    from piperack.launch.run import realtime_verdict
    kept = {'mode': 'realtime', 'steps': 4351, 'deadline_misses': 21, 'schedule_slip_s': 0.2}
    assert realtime_verdict(kept, 43.5) is None                                  # 0.48 % and 0.46 %
    many = realtime_verdict({**kept, 'deadline_misses': 22}, 43.5)               # 0.51 % missed
    assert many.startswith('REAL TIME NOT KEPT: 22 of 4351 periods (0.5 %)') and '0.20 s behind' in many
    stalled = realtime_verdict({**kept, 'deadline_misses': 2, 'schedule_slip_s': 5.0}, 43.5)   # two long stalls
    assert stalled is not None and 'sim time fell 5.00 s behind wall time' in stalled
    assert realtime_verdict({**kept, 'mode': 'lockstep', 'deadline_misses': 4000}, 43.5) is None


def test_a_record_that_lost_truth_samples_is_said_and_the_verdict_takes_the_plants_counts():
    """The one-CPU overload run of docs/SYSTEM.md, "When the launcher's record loses states": the plant ran
    2000 steps (2001 states) with 138 misses, the launcher's record held 1264 of them with 49."""
    from piperack.launch.monitor import DiagnosticEvent
    from piperack.launch.run import realtime_verdict, record_incomplete_line, truth_record_gap
    finished = DiagnosticEvent('plant_node', 'OK', 'finished: duration reached at t = 20.00 s',
                               {'finished': 'true', 'steps': '2000', 'deadline_misses': '138'})
    gap = truth_record_gap(1264, finished)
    assert gap == {'received': 1264, 'published': 2001, 'plant_deadline_misses': 138}
    line = record_incomplete_line(gap)
    assert line.startswith('RECORD INCOMPLETE: the launcher received 1264 of the 2001 /plant/truth samples')
    assert '138 deadline misses in 2000 steps' in line
    assert truth_record_gap(2001, finished) is None                     # whole
    assert truth_record_gap(1264, None) is None                         # the plant never said it finished
    assert truth_record_gap(10, DiagnosticEvent('plant_node', 'OK', 'x', {'finished': 'true'})) is None
    summary = {'mode': 'realtime', 'steps': 1264, 'deadline_misses': 49, 'schedule_slip_s': 0.0,
               'record_incomplete': gap}
    verdict = realtime_verdict(summary, 12.6)
    assert verdict.startswith('REAL TIME NOT KEPT: 138 of 2001 periods (6.9 %)')
