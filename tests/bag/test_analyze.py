"""piperack analyze: metrics from a bag equal metrics from the in-memory series; the committed sample
reproduces its stored metrics; every figure and the report are written."""
import json
import math
import shutil
from pathlib import Path

import pytest

from piperack import metrics
from piperack.bag import analyze, synthetic
from piperack.bag.recorder import BagRecorder, qos_profile
from piperack.cli import main as cli

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / 'bags' / 'samples' / 'case2_excerpt'
RELIABLE = qos_profile(history=1, depth=10, reliability=1, durability=2)


def assert_close(a, b, path=''):
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            assert_close(a[k], b[k], f'{path}.{k}')
    elif isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        assert math.isclose(a, b, rel_tol=0.0, abs_tol=1e-9), (path, a, b)
    else:
        assert a == b, (path, a, b)


def _record(run, bag):
    """Write a synthetic run into a bag through the recorder's writer."""
    with BagRecorder(bag, record_wall_clock=False) as rec:
        for _, topic, typ, data in synthetic.serialized(run):
            rec.add_topic(topic, typ, [RELIABLE])
            rec.write(topic, data)


def test_metrics_from_bag_equal_metrics_from_memory(tmp_path):
    run = synthetic.synthetic_run(duration_s=8.0, seed=3)
    _record(run, tmp_path / 'bag')
    s = run.series
    memory = metrics.summarize(s['/plant/truth'], s['/mpc/status'], s['/arm/status'])
    from_bag = analyze.bag_metrics(analyze.read_bag(tmp_path / 'bag'))
    for key in ('scenario', 'overrides', 'seed'):
        from_bag.pop(key)
    assert from_bag == memory  # exactly: the same doubles travel through CDR


@pytest.mark.parametrize('levels, keys', [((2.0, 5.0, 8.0), ['2', '5', '8']), ((2.5, 7.0), ['2.5', '7'])])
def test_bag_of_other_force_levels_gives_one_rmse_per_level(tmp_path, levels, keys):
    run = synthetic.synthetic_run(duration_s=8.0, seed=3, force_levels_N=levels)
    _record(run, tmp_path / 'bag')
    s = run.series
    memory = metrics.summarize(s['/plant/truth'], s['/mpc/status'], s['/arm/status'])
    data = analyze.read_bag(tmp_path / 'bag')
    from_bag = analyze.bag_metrics(data)
    assert list(from_bag['force_rmse_N']) == list(memory['force_rmse_N']) == keys
    assert all(0.0 < v < 0.3 for v in from_bag['force_rmse_N'].values())
    for key in ('scenario', 'overrides', 'seed'):
        from_bag.pop(key)
    assert from_bag == memory
    report = analyze.write_report(data, from_bag, tmp_path, has_plan=False).read_text()
    assert f'desired ramps {", ".join(keys)} N' in report


def test_sample_bag_reproduces_stored_metrics_and_writes_every_figure(tmp_path):
    expected = json.loads((SAMPLE.parent / 'case2_excerpt.metrics.json').read_text())
    assert cli.main(['analyze', str(SAMPLE), '--out', str(tmp_path)]) == 0
    got = json.loads((tmp_path / 'metrics.json').read_text())
    assert_close(got, expected)
    report = (tmp_path / 'report.md').read_text()
    for name in analyze.FIGURES:
        assert (tmp_path / name).stat().st_size > 10_000
        assert f']({name})' in report
    assert '0.0269' in report and 'theta_ss_error_rad' in report and 'over the planner' in report


def test_without_plan_the_path_is_plotted_alone(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(SAMPLE, bag)
    (bag / 'plan.json').unlink()
    analyze.analyze(bag, tmp_path / 'out')
    assert (tmp_path / 'out' / 'ee_path.png').is_file()
    assert 'path is shown alone' in (tmp_path / 'out' / 'report.md').read_text()
    analyze.analyze(bag, tmp_path / 'with_plan', plan_path=SAMPLE / 'plan.json')  # --plan
    assert 'over the planner' in (tmp_path / 'with_plan' / 'report.md').read_text()


def test_bag_without_status_topics_is_refused(tmp_path):
    with BagRecorder(tmp_path / 'bag') as rec:
        rec.add_topic('/clock', 'rosgraph_msgs/msg/Clock', [RELIABLE])
    with pytest.raises(ValueError, match='labelled topics'):
        analyze.bag_metrics(analyze.read_bag(tmp_path / 'bag'))


def test_sample_script_excerpts_a_source_bag(tmp_path):
    """The integrator's path: the same script excerpting a recorded bag (here the sample itself)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location('make_sample_bag', ROOT / 'scripts' / 'make_sample_bag.py')
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    out = tmp_path / 'excerpt'
    assert script.main([str(out), '--source', str(SAMPLE), '--start', '0', '--duration', '100',
                        '--every', '1']) == 0
    got = json.loads((tmp_path / 'excerpt.metrics.json').read_text())
    want = json.loads((SAMPLE.parent / 'case2_excerpt.metrics.json').read_text())
    got.pop('scenario'), want.pop('scenario')
    assert_close(got, want)
    assert json.loads((out / 'plan.json').read_text()) == json.loads((SAMPLE / 'plan.json').read_text())


def test_parameter_changes_are_marked_with_their_old_and_new_values(tmp_path, capsys):
    """A declaration gives the old value, each change is listed (the declaration is not), in the JSON
    file, the report and the command's output; a change with no earlier event shows the new value alone."""
    run = synthetic.synthetic_run(duration_s=4.0, seed=3)
    events = [synthetic.parameter_event(0, '/mpc_node', new={'mpc.mass_scale': 1.0}),
              synthetic.parameter_event(1_500_000_000, '/mpc_node', changed={'mpc.mass_scale': 1.25}),
              synthetic.parameter_event(2_000_000_000, '/robot1/plant_node', changed={'plant.gain': 3.0}),
              synthetic.parameter_event(2_500_000_000, '/mpc_node', changed={'mpc.mass_scale': 1.5})]
    _record(synthetic.SyntheticRun(run.messages + events, run.series, run.rates_hz), tmp_path / 'bag')
    assert cli.main(['analyze', str(tmp_path / 'bag'), '--out', str(tmp_path / 'out')]) == 0
    printed = capsys.readouterr().out
    changes = json.loads((tmp_path / 'out' / analyze.CHANGES_FILE).read_text())
    assert changes == [{'t': 1.5, 'node': 'mpc_node', 'name': 'mpc.mass_scale', 'old': 1.0, 'new': 1.25},
                       {'t': 2.0, 'node': 'plant_node', 'name': 'plant.gain', 'old': None, 'new': 3.0},
                       {'t': 2.5, 'node': 'mpc_node', 'name': 'mpc.mass_scale', 'old': 1.25, 'new': 1.5}]
    report = (tmp_path / 'out' / 'report.md').read_text()
    for t, label in (('1.500', 'mpc_node: mpc.mass_scale 1->1.25'), ('2.000', 'plant_node: plant.gain = 3'),
                     ('2.500', 'mpc_node: mpc.mass_scale 1.25->1.5')):
        assert f'- t = {t} s: {label}' in report
        assert f'parameter change at t = {t} s: {label}' in printed


def test_the_figures_carry_a_line_per_change(tmp_path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    change = analyze.ParameterChange(1.5, 'mpc_node', 'mpc.horizon', 10, 12)
    fig, ax = plt.subplots(2)
    analyze.mark_changes(ax, [change])
    assert [line.get_xdata()[0] for a in ax for line in a.get_lines()] == [1.5, 1.5]
    assert [t.get_text() for t in ax[0].texts] == ['mpc_node: mpc.horizon 10->12'] and not ax[1].texts
    plt.close(fig)
