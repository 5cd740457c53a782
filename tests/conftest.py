"""The suite's scheduling: which tests share a worker of a parallel session, which run alone, in what order.

`make test` runs the suite in two sessions (Makefile): every test not marked ``exclusive`` on two
workers (pytest-xdist, ``-n 2 --dist loadgroup --no-loadscope-reorder``), then the ``exclusive`` ones
(realtime runs and runs under a CPU hog: their measurements must not share the machine with another
test) in a plain session of their own.  A plain ``pytest`` runs everything in one process, as before.

Groups (a group is one unit of work of ``--dist loadgroup``, run on one worker in collection order; the
scheduler below takes them from the test's path: pytest-xdist's own ``xdist_group`` mark no longer
reaches its scheduler under pytest 9, which stores node ids apart from ``Item._nodeid``):

- tests/faults and tests/system/test_case1.py: one group.  The faults share the suite's ten ROS domains
  30..39 (tests/faults/fault_helpers.py), so they run one after another, and they compare their runs
  with the Case-1 run of test_case1 (the session fixture ``case1_reference`` below).
- tests/bridge: one group.  Its ROS domains come from a counter of the process (bridge_helpers.ros_env).
- tests/sweep: one group (the session's tiny sweep, tests/sweep/conftest.py, is run once).
- every other module: a group of its own, so a module fixture (one ``piperack run`` read by several
  tests) is set up once.  The system tests' ROS domains are distinct per test across modules
  (system_helpers.domain), so two modules on two workers never share a domain.

Order: the groups holding the longest runs first (LONG_FIRST), so that the two workers end together;
the bridge group second although it needs little CPU: its tests wait on wall-clock rates and
restarts, so beside the fault runs it leaves them the CPU, where at the end it left the machine idle.

DDS: every ROS participant of the suite (the tests' own, and every process they start) uses the
environment a launcher gives its run (piperack.runtime.dds.local_dds_environment, set in os.environ by
pytest_configure below): UDP on loopback only, unicast discovery, and a short announcement period (with
Fast DDS's defaults a participant that joins after another sees it only at that one's next
announcement, up to 3 s later; docs/SYSTEM.md, "Start-up").

Whole-arm references: the session's runs share one directory (``PIPERACK_REFERENCE_CACHE``, made by
pytest_configure below; piperack.runtime.reference_cache), so the reference of a scenario's inputs is
computed by the first run of the session that needs it and loaded, bit-identical, by every later one.

Numeric kernels: the pins of piperack.numerics are set in os.environ as this file loads, before NumPy,
so the tests' in-process chains and sweeps compute with the kernels of the runs they are compared with.

Option ``--update-expected-summaries``: the regression tests of the scenarios' summaries write their
runs' values into tests/system/expected_summaries.json instead of only comparing (system_helpers).
"""
from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

from piperack.numerics import pin_numeric_kernels

# The tests' own processes compute what they compare with the runs (in-process chains, sweeps): with
# the runs' numeric kernels (piperack.numerics), which NumPy reads when it loads.
if 'numpy' in sys.modules:
    raise RuntimeError('NumPy was imported before tests/conftest.py could pin its kernels (piperack.numerics): '
                       'a pytest plugin loaded it; the in-process results would not be comparable with the runs')
pin_numeric_kernels(os.environ)

TESTS = Path(__file__).resolve().parent
GROUPED_DIRECTORIES = ('faults', 'bridge', 'sweep')
GROUPED_MODULES = {'system/test_case1.py': 'faults'}
# Path prefixes (relative to tests/) whose groups start first, longest first (measured durations).
LONG_FIRST = ('faults/', 'system/test_case1.py', 'bridge/', 'system/test_case2_end_to_end.py',
              'system/test_arm_assist.py', 'system/test_launcher.py', 'system/test_multihost.py',
              'system/test_telemetry_matches_bag.py', 'system/', 'bag/', 'cli/test_assist_cmd.py', 'sweep/')


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption('--update-expected-summaries', action='store_true', default=False,
                     help='write the summaries of the scenario runs into tests/system/expected_summaries.json '
                          '(a deliberate change of behaviour; review the diff, then commit it)')


def pytest_configure(config: pytest.Config) -> None:
    from piperack.runtime.dds import local_dds_environment
    from piperack.runtime.reference_cache import SHARED_CACHE_ENV
    workdir = Path(tempfile.mkdtemp(prefix='piperack-tests-dds-'))
    config.add_cleanup(lambda: shutil.rmtree(workdir, ignore_errors=True))
    os.environ.update(local_dds_environment(workdir))
    if not os.environ.get(SHARED_CACHE_ENV):   # an xdist worker has its controller's (inherited)
        references = Path(tempfile.mkdtemp(prefix='piperack-tests-references-'))
        config.add_cleanup(lambda: shutil.rmtree(references, ignore_errors=True))
        os.environ[SHARED_CACHE_ENV] = str(references)


def _relative(item: pytest.Item) -> str:
    return Path(str(item.path)).resolve().relative_to(TESTS).as_posix()


def group_of(nodeid: str) -> str:
    """The group of a test by its node id (``tests/faults/test_load.py::test_x[a]`` -> ``faults``)."""
    path = nodeid.split('::', 1)[0]
    rel = path.split('tests/', 1)[1] if path.startswith('tests/') else path
    top = rel.split('/', 1)[0]
    return top if top in GROUPED_DIRECTORIES else GROUPED_MODULES.get(rel, rel)


def _rank(item: pytest.Item) -> int:
    rel = _relative(item)
    return next((i for i, prefix in enumerate(LONG_FIRST) if rel.startswith(prefix)), len(LONG_FIRST))


def _parallel(config: pytest.Config) -> bool:
    """True in the workers (and the controller) of an xdist session."""
    return hasattr(config, 'workerinput') or bool(getattr(config.option, 'numprocesses', None))


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config: pytest.Config, log):
    """``--dist loadgroup`` with the groups above (other --dist modes: pytest-xdist's own)."""
    if config.getvalue('dist') != 'loadgroup':
        return None
    from xdist.scheduler import LoadScopeScheduling

    class GroupScheduling(LoadScopeScheduling):
        def _split_scope(self, nodeid: str) -> str:
            return group_of(nodeid)

    return GroupScheduling(config, log)


@pytest.hookimpl(trylast=True)  # after -m/-k have deselected
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    exclusive = [i.nodeid for i in items if i.get_closest_marker('exclusive')]
    if exclusive and _parallel(config):
        raise pytest.UsageError(
            f'{len(exclusive)} test(s) marked exclusive (e.g. {exclusive[0]}) must run alone on the machine: '
            'deselect them here (-m "not exclusive") and run them in a session without -n (`make test` does both)')
    items.sort(key=_rank)  # stable: collection order within a rank


# A run directory for the session fixture case1_reference, shared by the sessions of one `make test`
# (unset: each session runs its own): the first session's run is kept there with its output, and the
# exclusive session reads it instead of running the same lockstep run again.
CASE1_REFERENCE_ENV = 'PIPERACK_CASE1_REFERENCE'
_OUTPUT = ('stdout.txt', 'stderr.txt')


@pytest.fixture(scope='session')
def case1_reference(tmp_path_factory):
    """Case 1 (config/case1_stabilization.yaml) as it is, lockstep, every node its own process: the claims of
    tests/system/test_case1.py and the undisturbed reference of the fault suite (system test slot 1)."""
    import sys
    sys.path.insert(0, str(TESTS / 'system'))
    from system_helpers import Run, piperack_run, scenario
    shared = os.environ.get(CASE1_REFERENCE_ENV, '')
    run_dir = Path(shared) if shared else tmp_path_factory.mktemp('case1')
    if shared and all((run_dir / name).is_file() for name in _OUTPUT):   # written after the run passed
        return Run(0, *((run_dir / name).read_text() for name in _OUTPUT), run_dir)
    run = piperack_run(scenario('case1_stabilization.yaml'), run_dir, slot=1)
    assert run.returncode == 0, run.stdout + run.stderr
    if shared:
        for name, text in zip(_OUTPUT, (run.stdout, run.stderr)):
            (run_dir / name).write_text(text)
    return run
