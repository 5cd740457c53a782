"""Node helpers without a graph: the parameter file lookup."""
from __future__ import annotations

from piperack.nodes.common import params_file


def test_params_file_is_the_last_one_given():
    argv = ['x', '--ros-args', '--params-file', 'a.yaml', '-r', '__node:=n', '--params-file', 'b.yaml']
    assert params_file(argv) == 'b.yaml'
    assert params_file(['x']) == '<no --params-file>'
