"""The host-local claim on a ROS domain (piperack.launch.supervise.domain_claim): a second launcher on
the host is refused at once, by a lock the kernel releases however the first one ends."""
from __future__ import annotations

import subprocess
import sys

import pytest

from piperack.launch.supervise import RunFailed, domain_claim

HOLD = '''
import sys, time
from pathlib import Path
from piperack.launch.supervise import domain_claim
with domain_claim(int(sys.argv[1]), Path(sys.argv[2])):
    print('held', flush=True)
    time.sleep(60)
'''


def test_a_claimed_domain_is_refused_and_free_again_after_the_claim(tmp_path):
    with domain_claim(7, tmp_path) as path:
        assert path.read_text().strip().isdigit()
        with pytest.raises(RunFailed, match='ROS_DOMAIN_ID=7 is in use by another run'):
            with domain_claim(7, tmp_path):
                pass
        with domain_claim(8, tmp_path):   # another domain is another claim
            pass
    with domain_claim(7, tmp_path):       # released
        pass


def test_the_claim_of_a_killed_launcher_is_released(tmp_path):
    holder = subprocess.Popen([sys.executable, '-c', HOLD, '9', str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == 'held'
        with pytest.raises(RunFailed):
            with domain_claim(9, tmp_path):
                pass
    finally:
        holder.kill()
        holder.wait(timeout=10)
    with domain_claim(9, tmp_path):
        pass
