"""The committed Foxglove layout: what piperack.viz.layout writes, reading only fields the nodes publish."""
import json
import re
from pathlib import Path

from piperack.bag import synthetic
from piperack.viz import layout

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = ROOT / 'docs' / 'foxglove' / 'piperack_layout.json'
# The fields every publisher of the contract carries (docs/INTERFACES.md "at least"), as the sample has them.
PUBLISHED = {'mpc/status': synthetic.MPC_FIELDS, 'arm/status': synthetic.ARM_FIELDS,
             'plant/truth': synthetic.TRUTH_FIELDS}


def test_committed_layout_is_the_generated_one():
    assert COMMITTED.read_text() == layout.layout_json(), 'run scripts/make_foxglove_layout.py'


def test_every_plotted_field_comes_from_a_user_script_reading_a_published_field():
    data = json.loads(COMMITTED.read_text())
    scripts = {}
    for node in data['userNodes'].values():
        source = node['sourceCode']
        topic = re.search(r'export const inputs = \["/(.+)"\]', source).group(1)
        output = re.search(r'export const output = "(.+)"', source).group(1)
        fields = set(re.findall(r'value\("(\w+)"\)', source))
        assert fields <= set(PUBLISHED[topic]), (topic, fields - set(PUBLISHED[topic]))
        scripts[output] = fields
    plotted = [p['value'] for cfg in data['configById'].values() for p in cfg.get('paths', [])]
    assert len(plotted) >= 14
    for path in plotted:
        output, _, field = path.rpartition('.')
        assert field in scripts[output], path


def test_layout_holds_the_scene_the_figures_and_the_diagnostics():
    data = json.loads(COMMITTED.read_text())
    panels = set(data['configById'])
    assert {'3D!robot', 'Plot!fig7a', 'Plot!fig7b', 'Plot!fig7cf', 'Plot!fig9', 'DiagnosticSummary!diagnostics'} \
        == panels
    shown = json.dumps(data['layout'])
    assert all(p in shown for p in panels)
    assert set(data['configById']['3D!robot']['topics']) == {'/robot_description', '/rack/markers',
                                                                '/rack/probe_force'}
