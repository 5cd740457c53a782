"""Helpers shared by every piperack node: QoS, parameters, diagnostics, watchdog, the spin loop.

A node is one ``rclpy.node.Node`` subclass taking its parameters from the scenario file given with
``--ros-args --params-file SCENARIO.yaml``: rclpy declares them from the overrides, :func:`load_section`
turns one section into a core dataclass strictly (piperack.core.config: an unknown key or a wrong type
is a ConfigError naming the key and the file), and :func:`spin_node` is the one failure handler: any
exception leaves the node with an ERROR on /diagnostics, the traceback in its log and exit status 1.
"""
from __future__ import annotations

import os
import sys
import traceback
from typing import Any, Callable, Mapping, TypeVar

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType, JumpThreshold
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

from piperack import interface
from piperack.core import config
from piperack.nodes import conversions as cv
from piperack.nodes.executor import LeanExecutor
from piperack.nodes.parameters import IMPLICIT_PARAMETERS, AppliedChange, ParameterGuard, plain
from piperack.runtime import scheduling
from piperack.runtime.dds import use_discovery_profile
from piperack.runtime.parent import LAUNCHER_PID_ENV, end_with_launcher, leave_within, wait_for_start

T = TypeVar('T')



def qos_profile(spec: interface.QosSpec) -> QoSProfile:
    """The rclpy profile of a contract QoS (piperack.interface)."""
    return QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local else DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST, depth=spec.depth)


RELIABLE = qos_profile(interface.RELIABLE)
LATCHED = qos_profile(interface.LATCHED)
REQUESTS = qos_profile(interface.REQUESTS)
STATE = qos_profile(interface.STATE)
SERIES = qos_profile(interface.SERIES)

EXIT_CONFIG_ERROR = 2
RUN_SECTION = 'run'


def params_file(argv: list[str] | None = None) -> str:
    """The scenario file named by ``--params-file`` in the process arguments (for error messages)."""
    argv = sys.argv if argv is None else argv
    files = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == '--params-file']
    return files[-1] if files else '<no --params-file>'


def parameter_tree(node: Node) -> dict[str, Any]:
    """The node's parameters (from the scenario file) as a nested tree, ROS' own ones removed."""
    flat = {}
    for name, param in node.get_parameters_by_prefix('').items():
        if name not in IMPLICIT_PARAMETERS:
            flat[name] = parameter_value(param)
    return config.unflatten(flat)


def parameter_value(param: Parameter) -> Any:
    """A parameter's value as plain Python (an array as a list)."""
    return plain(param.value)


def load_section(node: Node, cls: type[T], section: str, required: bool = True) -> T:
    """Section ``section`` of the node's parameters as dataclass ``cls`` (defaults if absent and not
    ``required``); raises ConfigError naming the file, the node and the key."""
    tree = parameter_tree(node)
    where = f'{params_file()}: {node.get_name()}.{section}'
    if section not in tree:
        if required:
            raise config.ConfigError(f'{where}: required section is missing')
        return config.build(cls, {}, where)
    if not isinstance(tree[section], Mapping):
        raise config.ConfigError(f'{where}: expected a mapping, got {tree[section]!r}')
    return config.build(cls, tree[section], where)


class Diagnostics:
    """The node's status on /diagnostics: published at once on every change and at 1 Hz wall time
    (so a stalled sim clock still shows the last status)."""

    def __init__(self, node: Node, qos: QoSProfile = RELIABLE) -> None:
        self._node = node
        self._pub = node.create_publisher(DiagnosticArray, interface.DIAGNOSTICS, qos)
        self._status: tuple[str, str, dict[str, object]] = ('OK', 'starting', {})
        # Key-values of every status from now on: what the node is, not what just happened (its scheduling).
        self.fixed: dict[str, str] = {}
        node.create_timer(1.0, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def level(self) -> str:
        return self._status[0]

    def report(self, level: str, message: str, **values: object) -> None:
        changed = (level, message) != self._status[:2]
        self._status = (level, message, dict(values))
        if changed:
            # One call site per severity: rclpy's logger refuses a site whose severity changes.
            text = f'{level}: {message} {values if values else ""}'.rstrip()
            logger = self._node.get_logger()
            if level == 'OK':
                logger.info(text)
            elif level == 'WARN':
                logger.warning(text)
            else:
                logger.error(text)
            self.publish()

    def publish(self) -> None:
        level, message, values = self._status
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [cv.diagnostic_status(self._node.get_name(), 'piperack', level, message,
                                           {**self.fixed, **values})]
        self._pub.publish(msg)


class PiperackNode(Node):
    """Base of the piperack nodes: sim time, parameters from the scenario, a Diagnostics reporter.

    Subclasses override :meth:`run` when they own their loop (the plant); the default spins.
    ``reception_batch_s``: None (a sample's callback runs as soon as it arrives) or the period of
    batched reception (piperack.nodes.executor) for a node that only records or watches.
    ``lazy_types``: message types whose samples never wake the node (piperack.nodes.executor): /clock,
    which the plant publishes just before the state (and the plant's own TimeSource receives too).
    """

    reception_batch_s: float | None = None
    lazy_types: tuple[type, ...] = (ClockMsg,)
    # True: the run's scheduling (:func:`schedule_process`) waits for :meth:`ready`, for a node whose first
    # period still does start-up work (the controllers build their models from the first state): at
    # real-time priority it would run seconds without blocking.  False: applied as soon as it is built.
    deferred_scheduling = False

    def __init__(self, name: str) -> None:
        super().__init__(name, parameter_overrides=[Parameter('use_sim_time', value=True)])
        self.diagnostics = Diagnostics(self)
        # Every parameter of the scenario file, declared with its descriptor (piperack.nodes.parameters):
        # rclpy's overrides are the file's values as rclpy parsed them (its own names and wildcards).
        self.parameter_guard = ParameterGuard(self, dict(self._parameter_overrides), params_file())
        self._scheduled = False

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """rclpy's set (the parameter services call it), screened first (piperack.nodes.parameters): a
        refused set answers with the reason and changes nothing; an accepted one waits for the node's
        next period boundary (:meth:`parameter_changes`)."""
        screened, reason = self.parameter_guard.screen(list(parameter_list))
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        old = {p.name: parameter_value(self.get_parameter(p.name)) for p in screened if self.has_parameter(p.name)}
        result = self.store_parameters(screened)
        if result.successful:
            self.parameter_guard.accepted(screened, old)
        return result

    def set_parameters(self, parameter_list: list[Parameter]) -> list[SetParametersResult]:
        return [self.set_parameters_atomically([p]) for p in parameter_list]

    def store_parameters(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """rclpy's own set, unscreened: for values already checked (a follower taking its owner's)."""
        return super().set_parameters_atomically(parameter_list)

    def parameter_changes(self, t: float) -> list[AppliedChange]:
        """The parameter changes to apply at this period boundary (sim time ``t`` [s]): the scheduled
        ones now due, and those accepted since the last boundary."""
        return self.parameter_guard.take_pending(t)

    def ready(self) -> None:
        """The node's start-up work is done: its run's scheduling applies from now on (once)."""
        if not self._scheduled:
            self._scheduled = True
            schedule_process(self.get_name(), parameter_tree(self).get(RUN_SECTION),
                             f'{params_file()}: {self.get_name()}.{RUN_SECTION}', self.diagnostics.report,
                             self.get_logger(), self.diagnostics.fixed)

    def run(self, executor: LeanExecutor) -> None:
        executor.spin()

    def on_sim_time(self, callback: Callable[[int], None]) -> None:
        """Call ``callback(now_ns)`` whenever sim time advances: a jump callback on the clock rclpy's
        TimeSource drives from /clock, so a watchdog needs no /clock subscription of its own (one
        message fewer per control period)."""
        clock = self.get_clock()
        self._sim_time_handle = clock.create_jump_callback(
            JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=None, on_clock_change=False),
            post_callback=lambda jump: callback(clock.now().nanoseconds))

    def reject(self, topic: str, reason: str) -> None:
        """A malformed message was dropped: say so (WARN, the topic's full name), never apply it."""
        name = self.resolve_topic_name(topic)
        self.diagnostics.report('WARN', f'rejected {name}: {reason}', topic=name, reason=reason)


def spin_node(factory: Callable[[], PiperackNode]) -> int:
    """Build the node and spin it; the one failure handler of every node.

    Exit status: 0 on shutdown (Ctrl-C / SIGTERM / the node finishing); 2 when the node refuses its
    configuration (piperack.core.config.REFUSALS: a ConfigError, or a feasibility error of the core
    such as ArmReferenceError, in the constructor or at its first steps): the traceback (none for a
    ConfigError in the constructor: its message names the key and the file), then one line
    :func:`piperack.core.config.refusal_line` last, which the launcher quotes instead of the stack;
    1 on any other exception (logged with its traceback and reported as ERROR on /diagnostics), and 1
    when the teardown after that outlasts its deadline (piperack.runtime.parent.leave_within).
    """
    try:
        node = factory()
    except Exception as exc:
        refused = isinstance(exc, config.REFUSALS)
        stack = '' if isinstance(exc, config.ConfigError) else traceback.format_exc()  # it names key and file
        reason = config.refusal_line(exc) if refused else f'start-up failed: {type(exc).__name__}: {exc}'
        print(f'{stack}{reason}', file=sys.stderr, flush=True)
        return EXIT_CONFIG_ERROR if refused else 1
    executor = LeanExecutor(batch_period_s=node.reception_batch_s, lazy_types=node.lazy_types)
    executor.add_node(node)
    try:
        node.run(executor)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except Exception as exc:  # the one failure handler: report, then die loudly
        node.get_logger().fatal(f'{type(exc).__name__}: {exc}\n{traceback.format_exc()}')
        try:
            node.diagnostics.report('ERROR', f'{type(exc).__name__}: {exc}')
        except Exception:  # the context may already be shut down; the log has the error
            pass
        if isinstance(exc, config.REFUSALS):   # after the stack: the log's last word, for the launcher
            print(config.refusal_line(exc), file=sys.stderr, flush=True)
            return EXIT_CONFIG_ERROR
        return 1
    finally:
        leave_within()   # a teardown that hangs must not leave the node running (piperack.runtime.parent)
        executor.shutdown()
        node.destroy_node()


def join_domain(args: list[str] | None, **init_options: Any) -> bool:
    """Every node's start (piperack.runtime): its launcher's start gate (False: the run was refused,
    and the node leaves without joining the ROS domain), piperack's discovery profile unless one is
    named, ``rclpy.init(args, **init_options)``, then SIGTERM when its launcher exits.  The caller's
    SIGTERM handling (rclpy's, or its own installed before) makes that signal a clean stop."""
    if not wait_for_start():
        print('the launcher did not start the run (see its output): leaving before joining the ROS domain',
              file=sys.stderr)
        return False
    use_discovery_profile()
    rclpy.init(args=args, **init_options)
    end_with_launcher()
    return True


def schedule_process(name: str, run_tree: Any, where: str, report: Callable[[str, str], None],
                     logger: Any, fields: dict[str, str]) -> scheduling.Grant | None:
    """In a realtime run (``run_tree``: the node's ``run`` section), the scheduling of
    piperack.runtime.scheduling for node ``name``: the control path under SCHED_FIFO with its memory
    locked, an observer at its nice value.  What was granted goes into ``fields`` (the key-values of
    the node's every status); what was refused is said with ``report(level, message)`` (WARN, with the
    way to grant it); a real-time overrun later as ERROR, and ``fields`` then say the process was
    demoted.  None outside a realtime run."""
    if not isinstance(run_tree, Mapping):
        return None
    run = config.build(interface.RunParams, run_tree, where)
    if run.mode != 'realtime':
        return None

    def overrun() -> None:
        fields['scheduling_granted'] = 'other (demoted after a real-time overrun)'
        report('ERROR', f'real-time overrun: a thread ran {run.realtime.rt_time_limit_s:g} s at real-time '
               'priority without blocking; demoted to normal scheduling')
    grant = scheduling.apply_scheduling(run.realtime, name, overrun)
    if grant is None:
        return None
    fields.update(grant.fields())
    if grant.complete:
        logger.info(f'scheduling: {grant.granted}, memory locked {grant.memory_locked}, gc frozen {grant.gc_frozen}')
    elif LAUNCHER_PID_ENV in os.environ:   # its launcher said so in one line before the start
        logger.warning(f'scheduling: {grant.granted}, not granted: {grant.fields()["scheduling_refused"]}')
    else:
        report('WARN', f'real-time scheduling not granted ({grant.fields()["scheduling_refused"]}): running '
               f'{grant.granted}; {scheduling.GRANT_HINT}')
    return grant


def started(node: PiperackNode) -> PiperackNode:
    """A node just built: its run's scheduling applies now unless it waits for :meth:`PiperackNode.ready`."""
    if not node.deferred_scheduling:
        node.ready()
    return node


def main_for(factory: Callable[[], PiperackNode], args: list[str] | None = None) -> int:
    """``main()`` of a node: :func:`join_domain`, :func:`spin_node` of the node under its run's
    scheduling (:func:`started`), shutdown."""
    if not join_domain(args):
        return 0
    try:
        return spin_node(lambda: started(factory()))
    finally:
        # The shutdown is no period: at real-time priority its teardown (the middleware's threads, the
        # interpreter's exit with the SIGXCPU handler reset) would count against RLIMIT_RTTIME.
        scheduling.demote()
        rclpy.try_shutdown()
