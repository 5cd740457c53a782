"""The run's fork server: its node processes are forked from one process that has imported their libraries.

Every node is its own OS process, as before; what changes is where it comes from.  Started with
``python -m <node module>``, each node spent most of its start importing numpy, scipy, OSQP,
Pinocchio, PyBullet and rclpy again (``python -m piperack.bench.startup_bench`` measures both ways,
side by side).  The launcher now starts one server per run (``python -m piperack.launch.forkserver
MODULE...``, in its own session, with the run's environment), which imports the run's node modules
once, freezes what it imported out of the garbage collector (so the children do not copy those pages
by touching them), and then forks a child per request.  The child becomes the node: its own session,
the node's log on stdout and stderr, /dev/null on stdin, the run directory, the run's environment with
the start pipe it was sent, ``sys.argv`` of ``python -m <module> ...``, its name as the process name
(``ps -o comm``, ``pgrep``), then ``sys.exit(<module>.main())`` with the interpreter's normal exit
(atexit, the finalisers), as ``python -m`` would.

A fork is only safe from a process with one thread: should the imports have started one (a library
without the run's single-thread BLAS settings, say), the server says so in its log and each child
executes ``python -m <module>`` instead, which is the old way and costs the old imports.  So does
every child when the launcher's environment has ``PIPERACK_FORK_NODES=0`` (the server then imports
nothing): for comparing the two ways, and for a library that misbehaves after a fork.

Parenthood: the server asks for SIGTERM when the launcher exits, its children for SIGTERM when the
server does (piperack.runtime.parent, LAUNCHER_PID_ENV names the server to them), so a killed launcher
still stops every node.  The launcher talks to the server over a SOCK_SEQPACKET socket pair: a request
(JSON, the log and start-pipe descriptors attached) is answered with the child's pid, and every exit
of a child is reported with its status as subprocess would give it (-N: killed by signal N).
"""
from __future__ import annotations

import ctypes
import gc
import importlib
import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from piperack.runtime.parent import LAUNCHER_PID_ENV, START_FD_ENV, end_with_launcher

SERVER_FD_ENV = 'PIPERACK_FORKSERVER_FD'
FORK_ENV = 'PIPERACK_FORK_NODES'   # '0': execute every node (python -m), as before the server (module text)
_MAX_MESSAGE = 1 << 20   # bytes of one request (argv and environment)
_PR_SET_NAME = 15        # linux/prctl.h: the thread's name, /proc/<pid>/comm (15 bytes)
REPLY_TIMEOUT_S = 60.0   # for an answer (the first waits for the imports): RunParams' default start-up bound


@dataclass(frozen=True)
class _Request:
    name: str
    module: str
    argv: list[str]
    env: dict[str, str]
    cwd: str
    log_fd: int
    start_fd: int | None


class _Fork(Exception):
    """Raised in the forked child to leave the server's loop and become ``request``'s node."""

    def __init__(self, request: _Request, server_pid: int) -> None:
        super().__init__(request.name)
        self.request = request
        self.server_pid = server_pid


# ---------------------------------------------------------------------------------------------- server

def _threads() -> dict[int, str]:
    """tid -> name of this process's threads (Linux /proc)."""
    names = {}
    for tid in os.listdir('/proc/self/task'):
        try:
            with open(f'/proc/self/task/{tid}/comm') as f:
                names[int(tid)] = f.read().strip()
        except OSError:
            pass
    return names


def lttng_fork_hooks() -> bool:
    """Register LTTng-UST's own fork handlers around os.fork, when this process has loaded it; whether it has.

    rclpy's libraries are built with ROS 2 tracing, whose LTTng-UST library starts two listener threads
    when it is loaded (looking for a tracing session daemon).  A fork copies only the forking thread:
    LTTng-UST's answer is its before/after-fork functions (what its ``liblttng-ust-fork.so`` wrapper
    calls): they hold its locks over the fork, and in the child drop the parent's state and start the
    child's own listeners, as in any process that loaded the library."""
    paths = set()
    with open('/proc/self/maps') as f:
        for line in f:
            path = line.split()[-1]
            if 'liblttng-ust' in os.path.basename(path):
                paths.add(path)
    for path in sorted(paths):
        lib = ctypes.CDLL(path)
        try:
            before, parent, child = lib.ust_before_fork, lib.ust_after_fork_parent, lib.ust_after_fork_child
        except AttributeError:   # the tracepoint provider library, not the tracer
            continue
        sigset = ctypes.create_string_buffer(128)   # sigset_t: the signals blocked over the fork
        os.register_at_fork(before=lambda: before(sigset), after_in_parent=lambda: parent(sigset),
                            after_in_child=lambda: child(sigset))
        return True
    return False


def preload(modules: Sequence[str]) -> dict[int, str]:
    """Import rclpy, then ``modules``; returns the threads (tid -> name) a fork would lose: {} when a
    fork is safe.  A module that fails to import is left to fail again in its node, where the traceback
    goes to that node's log as with ``python -m``."""
    before = set(_threads())
    importlib.import_module('rclpy')
    started_by_lttng = set(_threads()) - before
    if started_by_lttng and not lttng_fork_hooks():
        started_by_lttng = set()
    for module in modules:
        try:
            importlib.import_module(module)
        except Exception as exc:  # reported by the node that needs it
            print(f'forkserver: importing {module} failed ({type(exc).__name__}: {exc}); its node will '
                  f'import it again and fail in its own log', file=sys.stderr)
    return {tid: name for tid, name in _threads().items() if tid != os.getpid() and tid not in started_by_lttng}


def _receive(sock: socket.socket) -> _Request | None:
    """The next request, None at the end of the stream (the launcher closed its end)."""
    data, fds, _, _ = socket.recv_fds(sock, _MAX_MESSAGE, 2)
    if not data:
        for fd in fds:
            os.close(fd)
        return None
    body = json.loads(data)
    return _Request(body['name'], body['module'], body['argv'], body['env'], body['cwd'], fds[0],
                    fds[1] if len(fds) > 1 else None)


def _send(sock: socket.socket, message: dict[str, Any]) -> None:
    sock.sendall(json.dumps(message).encode())


def _reap(sock: socket.socket) -> None:
    """Report every child that has exited since the last call."""
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        _send(sock, {'exited': pid, 'code': os.waitstatus_to_exitcode(status)})


def serve(sock: socket.socket, can_fork: bool) -> None:
    """Fork a child per request and report its pid and, later, its exit; returns at the end of the
    stream.  In a child, raises _Fork."""
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    signal.signal(signal.SIGCHLD, lambda signum, frame: None)
    signal.set_wakeup_fd(wake_w)
    try:
        while True:
            ready, _, _ = select.select([sock, wake_r], [], [])
            if wake_r in ready:
                os.read(wake_r, 4096)
            try:
                _reap(sock)
                request = _receive(sock) if sock in ready else None
            except OSError:   # the launcher is gone (and with it, by parenthood, this server soon)
                return
            if sock in ready:
                if request is None:
                    return
                sys.stdout.flush()
                sys.stderr.flush()
                server_pid = os.getpid()
                pid = os.fork()
                if pid == 0:
                    signal.set_wakeup_fd(-1)
                    for fd in (wake_r, wake_w):
                        os.close(fd)
                    sock.close()
                    raise _Fork(request, server_pid)
                for fd in (request.log_fd, request.start_fd):
                    if fd is not None:
                        os.close(fd)
                _send(sock, {'spawned': pid, 'forked': can_fork})
    finally:
        signal.set_wakeup_fd(-1)


def become_node(request: _Request, server_pid: int, can_fork: bool) -> int:
    """In the forked child: take the node's place (module text) and run its ``main()``; the exit code.
    Without a safe fork, execute ``python -m <module>`` instead (never returns)."""
    for sig in (signal.SIGCHLD, signal.SIGTERM, signal.SIGPIPE):
        signal.signal(sig, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    os.setsid()
    os.dup2(request.log_fd, 1)
    os.dup2(request.log_fd, 2)
    os.close(request.log_fd)
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.close(devnull)
    os.chdir(request.cwd)
    env = {**request.env, LAUNCHER_PID_ENV: str(server_pid)}   # not getppid(): the server may be gone
    if request.start_fd is not None:
        env[START_FD_ENV] = str(request.start_fd)
    end_with_launcher(env)   # from the fork on, not only once the node joins the domain
    if not can_fork:
        if request.start_fd is not None:
            os.set_inheritable(request.start_fd, True)
        os.execve(sys.executable, [sys.executable, '-m', request.module, *request.argv], env)
    os.environ.clear()
    os.environ.update(env)
    libc = ctypes.CDLL(None)
    libc.prctl(_PR_SET_NAME, request.name.encode()[:15], 0, 0, 0)
    module = importlib.import_module(request.module)
    sys.argv = [module.__file__ or request.module, *request.argv]
    return module.main()


def main(argv: list[str] | None = None) -> int:
    """``python -m piperack.launch.forkserver MODULE...`` with SERVER_FD_ENV naming its socket."""
    modules = list(sys.argv[1:] if argv is None else argv)
    sock = socket.socket(fileno=int(os.environ.pop(SERVER_FD_ENV)))
    end_with_launcher()
    can_fork = os.environ.get(FORK_ENV, '1') != '0'
    if not can_fork:
        print(f'forkserver: {FORK_ENV}=0: every node executes python -m <module>', file=sys.stderr)
    elif unsafe := preload(modules):
        can_fork = False
        print(f'forkserver: the imports started threads ({", ".join(f"{t} {n}" for t, n in unsafe.items())}): a '
              f'fork would lose them, so every node executes python -m <module> instead (its imports again)',
              file=sys.stderr)
    gc.collect()
    gc.freeze()
    try:
        serve(sock, can_fork)
        return 0
    except _Fork as fork:   # in the child; the node runs outside the handler, its errors unchained to it
        request, server_pid = fork.request, fork.server_pid
    return become_node(request, server_pid, can_fork)


# ---------------------------------------------------------------------------------------------- client

class ForkServerLost(RuntimeError):
    """The fork server exited (or never answered): no node can be started any more."""


class ForkedProcess:
    """A node process forked by the server, with the part of subprocess.Popen the supervisor uses.  The
    request is sent at once and answered in order; ``pid`` waits for the answer, so a launcher can
    start all its nodes and do its checks while the server is still importing."""

    def __init__(self, server: ForkServer) -> None:
        self._server = server
        self._pid: int | None = None
        self.forked = False   # set with the pid; False: the server executed python -m <module> instead
        self.returncode: int | None = None

    @property
    def pid(self) -> int:
        """The process id; ForkServerLost when the server exited before it answered."""
        if self._pid is None:
            self._server.answer(self)
        assert self._pid is not None
        return self._pid

    def poll(self) -> int | None:
        if self.returncode is None:
            self._server.collect()
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while (code := self.poll()) is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired(f'pid {self._pid}', timeout or 0.0)
            time.sleep(0.02)
        return code

    def send_signal(self, sig: int) -> None:
        """Signal the process while it runs (never one that has exited: its pid may be another's)."""
        if self.poll() is None:
            os.kill(self.pid, sig)


class ForkServer:
    """The launcher's end: the server process (started here) and the children it forked for us."""

    def __init__(self, modules: Sequence[str], env: dict[str, str], cwd: Path, log_path: Path) -> None:
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self._lock = threading.Lock()
        self._pending: deque[ForkedProcess] = deque()   # requests sent, not answered yet (in order)
        self._children: dict[int, ForkedProcess] = {}
        self._lost = False   # the server's end of the socket is closed: it exited, or close() was called
        with log_path.open('wb') as log:
            self.process = subprocess.Popen(
                [sys.executable, '-m', __name__, *modules], stdin=subprocess.DEVNULL, stdout=log,
                stderr=subprocess.STDOUT, cwd=cwd, start_new_session=True, pass_fds=(theirs.fileno(),),
                env={**env, LAUNCHER_PID_ENV: str(os.getpid()), SERVER_FD_ENV: str(theirs.fileno())})
        theirs.close()
        self._sock = ours
        self.log_path = log_path

    def spawn(self, name: str, module: str, argv: list[str], env: dict[str, str], cwd: Path, log_fd: int,
              start_fd: int | None = None) -> ForkedProcess:
        """Request node ``name``: ``python -m module *argv`` in effect (module text).  The descriptors are
        duplicated into the request: the caller may close its own at once."""
        body = json.dumps({'name': name, 'module': module, 'argv': argv, 'env': env, 'cwd': str(cwd)}).encode()
        fds = [log_fd] if start_fd is None else [log_fd, start_fd]
        with self._lock:
            if self._lost:
                raise ForkServerLost(self._gone())
            try:
                socket.send_fds(self._sock, [body], fds)
            except OSError as exc:
                raise ForkServerLost(f'{self._gone()} ({exc})') from None
            child = ForkedProcess(self)
            self._pending.append(child)
            return child

    def answer(self, child: ForkedProcess) -> None:
        """Wait (at most REPLY_TIMEOUT_S) for the server's answer to ``child``'s request."""
        deadline = time.monotonic() + REPLY_TIMEOUT_S
        with self._lock:
            while child._pid is None:
                if self._lost:
                    raise ForkServerLost(self._gone())
                message = self._receive(max(0.0, deadline - time.monotonic()))
                if message is None:
                    raise ForkServerLost(f'the fork server did not answer within {REPLY_TIMEOUT_S:g} s; see '
                                         f'{self.log_path}')
                self._take(message)

    def collect(self) -> None:
        """Take what the server has reported so far (pids, exits)."""
        with self._lock:
            while not self._lost and (message := self._receive(0.0)) is not None:
                self._take(message)
            if self._lost:
                self._orphaned()

    def close(self, timeout_s: float = 5.0) -> int:
        """End the server (its children should have exited already); its exit status."""
        with self._lock:
            self._sock.close()
            self._lost = True
        try:
            return self.process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait()

    def _receive(self, timeout_s: float) -> dict[str, Any] | None:
        """The next message, None when none came within ``timeout_s`` or the server is gone (then _lost)."""
        ready, _, _ = select.select([self._sock], [], [], timeout_s)
        if not ready:
            return None
        try:
            data = self._sock.recv(_MAX_MESSAGE)
        except ConnectionError:
            data = b''
        if not data:
            self._lost = True
            return None
        message: dict[str, Any] = json.loads(data)
        return message

    def _take(self, message: dict[str, Any]) -> None:
        if 'spawned' in message:
            child = self._pending.popleft()
            child._pid, child.forked = message['spawned'], message['forked']
            self._children[child._pid] = child
        elif (exited := self._children.get(message.get('exited', -1))) is not None:
            exited.returncode = message['code']

    def _orphaned(self) -> None:
        """The server has exited: its children were sent SIGTERM as it did (parenthood, module text), and
        their statuses went with it; each is reported killed by SIGTERM once its process is gone (a request
        it never answered: at once)."""
        for child in [*self._pending, *self._children.values()]:
            if child.returncode is None and (child._pid is None or not _alive(child._pid)):
                child.returncode = -signal.SIGTERM

    def _gone(self) -> str:
        return f'the fork server has exited (status {self.process.poll()}); see {self.log_path}'


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists and has not exited (a zombie has)."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


if __name__ == '__main__':
    sys.exit(main())
