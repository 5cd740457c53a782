"""Reproducer: the first call to a node's service, answered or lost, by how the client's endpoints were discovered.

Two processes in ROS domain DOMAIN with a run's DDS environment (UDP on loopback, unicast discovery):
a server node spinning piperack's LeanExecutor (``--plain``: rclpy's SingleThreadedExecutor), and a
client process that calls its ``get_parameters`` once as soon as ``wait_for_service`` says it is
offered.  Per trial the script prints whether that first call was answered within CALL_TIMEOUT_S and
how many ``failed to send response`` warnings the server wrote.  Modes (``--mode``):

- ``server-first``: the server runs, then the client process starts (the usual order);
- ``client-first``: the client's node and client exist before the server process starts;
- ``stopped``: both nodes know each other; the server process is stopped (SIGSTOP) while the client
  creates its client and sends the request, and continued STOP_S later (a starved server);
- ``lost-reader``: both nodes know each other; in the server process gdb drops the first datagram
  that announces the client's reply reader (GDB_DROP), as a datagram lost or late under load would
  be: the server learns of the client's request writer, and takes its request, before its reply reader.

Needs gdb and nm for ``lost-reader``.

    PYTHONPATH=src nice -n 19 python scripts/service_reply_race.py --mode lost-reader --trials 10
"""
from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DOMAIN = 111
CALL_TIMEOUT_S = 10.0
STOP_S = 1.5
SERVICE = '/race_server/get_parameters'

SERVER = '''
import sys, rclpy
from rclpy.executors import SingleThreadedExecutor
from piperack.nodes.executor import LeanExecutor
rclpy.init()
node = rclpy.create_node('race_server')
node.declare_parameter('answer', 42)
executor = SingleThreadedExecutor() if sys.argv[1] == 'plain' else LeanExecutor()
executor.add_node(node)
print('server up', flush=True)
try:
    executor.spin()
except BaseException:
    pass
'''

CLIENT = f'''
import sys, time, rclpy
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor
import threading
rclpy.init()
node = rclpy.create_node('race_client')
executor = SingleThreadedExecutor()
executor.add_node(node)
threading.Thread(target=executor.spin, daemon=True).start()
if sys.argv[1] == 'client-first':
    client = node.create_client(GetParameters, '{SERVICE}')
print('client node up', flush=True)
if sys.argv[1] in ('stopped', 'lost-reader'):
    while '/race_server' not in node.get_fully_qualified_node_names():
        time.sleep(0.05)
    print('sees server', flush=True)
    sys.stdin.readline()                      # the parent stopped or armed the server
if sys.argv[1] != 'client-first':
    client = node.create_client(GetParameters, '{SERVICE}')
if not client.wait_for_service(timeout_sec=30.0):
    print('RESULT not-offered', flush=True)
    sys.exit(0)
print('offered', flush=True)
future = client.call_async(GetParameters.Request(names=['answer']))
t0 = time.monotonic()
while not future.done() and time.monotonic() - t0 < {CALL_TIMEOUT_S}:
    time.sleep(0.01)
print('RESULT', 'answered' if future.done() else 'lost', flush=True)
'''

# gdb's Python in the server process: the first datagram that carries the client's reply reader
# announcement (its topic name) is dropped on arrival, as a lost UDP datagram would be; Fast DDS repairs
# it after the client's next discovery heartbeat (EDP: 1 s).  MessageReceiver::processCDRMsg(this,
# source, reception, CDRMessage_t* msg) returns void; CDRMessage_t starts {octet* buffer; uint32 pos,
# max_size, reserved_size, length}.
GDB_DROP = """
set confirm off
handle SIGSTOP SIGCONT SIG32 SIG33 SIG34 SIG35 nostop noprint pass
python
import gdb
NEEDLE = b'rr/race_server/get_parametersReply'
class Drop(gdb.Breakpoint):
    dropped = 0
    def stop(self):
        if Drop.dropped:
            return False
        inf = gdb.selected_inferior()
        msg = int(gdb.parse_and_eval('$rcx'))
        buf = int.from_bytes(inf.read_memory(msg, 8).tobytes(), 'little')
        length = int.from_bytes(inf.read_memory(msg + 20, 4).tobytes(), 'little')
        if NEEDLE not in inf.read_memory(buf, length).tobytes():
            return False
        Drop.dropped += 1
        gdb.execute('set $rip = *(long *)$rsp')
        gdb.execute('set $rsp = $rsp + 8')
        gdb.write('DROPPED\\n')
        return False
Drop('*%s' % ADDRESS)
end
echo ARMED\\n
continue
"""


def process_cdr_msg_address(pid: int) -> str:
    """Where MessageReceiver::processCDRMsg is in process ``pid`` (its libfastrtps base + the symbol's offset)."""
    for line in Path(f'/proc/{pid}/maps').read_text().splitlines():
        fields = line.split()
        if len(fields) == 6 and 'libfastrtps.so' in fields[5] and int(fields[2], 16) == 0:
            base, lib = int(fields[0].split('-')[0], 16), fields[5]
            break
    else:
        raise RuntimeError('no libfastrtps in the server')
    symbols = subprocess.run(['nm', '-D', lib], capture_output=True, text=True, check=True).stdout
    found = re.search(r'^([0-9a-f]+) T _ZN8eprosima8fastrtps4rtps15MessageReceiver13processCDRMsg\S*$', symbols, re.M)
    if not found:
        raise RuntimeError('no MessageReceiver::processCDRMsg in ' + lib)
    return hex(base + int(found.group(1), 16))


def environment() -> dict[str, str]:
    from piperack.runtime.dds import local_dds_environment
    src = str(Path(__file__).resolve().parents[1] / 'src')
    return {**os.environ, **local_dds_environment(), 'ROS_DOMAIN_ID': str(DOMAIN), 'PYTHONUNBUFFERED': '1',
            'PYTHONPATH': src}


def wait_line(proc: subprocess.Popen, text: str, timeout: float = 30.0) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        line = proc.stdout.readline()
        if text in line:
            return
        if not line and proc.poll() is not None:
            break
    raise RuntimeError(f'no {text!r} from {proc.args}')


def trial(mode: str, executor: str) -> tuple[str, int]:
    env = environment()
    with tempfile.TemporaryFile('w+') as server_err, tempfile.NamedTemporaryFile('w+') as gdb_out:
        def start_server() -> subprocess.Popen:
            return subprocess.Popen([sys.executable, '-c', SERVER, executor], stdout=subprocess.PIPE,
                                    stderr=server_err, text=True, env=env)
        client = None
        gdb = None
        server = None
        try:
            if mode == 'client-first':
                client = subprocess.Popen([sys.executable, '-c', CLIENT, mode], stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, text=True, env=env)
                wait_line(client, 'client node up')
                time.sleep(1.0)
                server = start_server()
            else:
                server = start_server()
                wait_line(server, 'server up')
                if mode == 'lost-reader':
                    gdb = subprocess.Popen(['gdb', '-q', '-nx', '-iex', 'set pagination off',
                                            '-p', str(server.pid)], stdin=subprocess.PIPE,
                                           stdout=gdb_out, stderr=subprocess.STDOUT, text=True)
                    gdb.stdin.write(GDB_DROP.replace('ADDRESS', repr(process_cdr_msg_address(server.pid))))
                    gdb.stdin.flush()
                    t_end = time.monotonic() + 120.0
                    while 'ARMED' not in Path(gdb_out.name).read_text() and time.monotonic() < t_end:
                        time.sleep(0.2)
                    time.sleep(0.5)
                client = subprocess.Popen([sys.executable, '-c', CLIENT, mode], stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, text=True, env=env)
                wait_line(client, 'client node up')
                if mode in ('stopped', 'lost-reader'):
                    wait_line(client, 'sees server')
                    time.sleep(1.0)   # the server has seen the client's participant and node too
                    if mode == 'stopped':
                        server.send_signal(signal.SIGSTOP)
                    client.stdin.write('go\n')
                    client.stdin.flush()
                    if mode == 'stopped':
                        time.sleep(STOP_S)
                        server.send_signal(signal.SIGCONT)
            result = 'no-result'
            for line in client.stdout:
                if line.startswith('RESULT'):
                    result = line.split()[1]
                    break
            time.sleep(0.5)
        finally:
            for proc in (client, server, gdb):
                if proc is not None and proc.poll() is None:
                    if proc is server:
                        proc.send_signal(signal.SIGCONT)
                    proc.kill()
                    proc.wait()
        if gdb is not None and 'DROPPED' not in Path(gdb_out.name).read_text():
            result += ' (nothing dropped)'
        server_err.seek(0)
        failures = server_err.read().count('failed to send response')
    return result, failures


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--mode', choices=('server-first', 'client-first', 'stopped', 'lost-reader'),
                    default='lost-reader')
    ap.add_argument('--plain', action='store_true', help="rclpy's SingleThreadedExecutor in the server")
    ap.add_argument('--trials', type=int, default=10)
    args = ap.parse_args()
    executor = 'plain' if args.plain else 'lean'
    lost = warned = 0
    for k in range(args.trials):
        result, failures = trial(args.mode, executor)
        lost += result != 'answered'
        warned += failures > 0
        print(f'trial {k + 1}: first call {result}; server warnings "failed to send response": {failures}',
              flush=True)
    print(f'{args.mode}, {executor} server: {lost}/{args.trials} first calls unanswered, '
          f'{warned}/{args.trials} servers warned')


if __name__ == '__main__':
    main()
