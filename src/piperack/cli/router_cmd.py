"""`piperack zenoh-router`: see piperack.bridge.router."""
from __future__ import annotations

from piperack.bridge.router import main

__all__ = ['main']
