"""A control-path node whose loop never blocks (tests/launch/test_realtime_scheduling.py): once its run's real-time
scheduling applies it spins, as a controller stuck in a loop would."""
from __future__ import annotations

import sys

from piperack.nodes import common
from piperack.nodes.executor import LeanExecutor


class SpinningNode(common.PiperackNode):
    deferred_scheduling = True

    def __init__(self) -> None:
        super().__init__('spinning_node')   # the launcher names it with __node:=

    def run(self, executor: LeanExecutor) -> None:
        self.ready()
        self.diagnostics.report('OK', 'spinning')
        while True:
            pass


if __name__ == '__main__':
    sys.exit(common.main_for(SpinningNode))
