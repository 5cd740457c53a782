#!/usr/bin/env python3
"""Write the committed Foxglove layout, docs/foxglove/piperack_layout.json, from piperack.viz.layout.

    .venv/bin/python scripts/make_foxglove_layout.py [OUT.json]

tests/viz/test_layout_file.py checks that the committed file is what this writes.
"""
from __future__ import annotations

import sys
from pathlib import Path

from piperack.viz.layout import layout_json

DEFAULT = Path(__file__).resolve().parents[1] / 'docs' / 'foxglove' / 'piperack_layout.json'

if __name__ == '__main__':
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT
    out.write_text(layout_json())
    print(f'wrote {out}')
