"""The main job of `make run`.

Until the distributed system lands, the most complete thing that works end to end is the robot model
and start-pose geometry summary; this module says so when it runs.
"""
from __future__ import annotations

from piperack.cli import model_cmd


def main(argv: list[str] | None = None) -> int:
    print('piperack main job: the distributed Case-2 run is not wired yet; printing the model summary.')
    return model_cmd.main(list(argv or []))
