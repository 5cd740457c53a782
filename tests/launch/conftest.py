"""The launcher's tests that start a real run use the system tests' runs and ROS domains (system_helpers)."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'system'))
