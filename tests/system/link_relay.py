"""A userspace TCP relay that emulates a thin link's delay and loss (and, without root, its rate).

The kernel here has no ``sch_netem``, so delay and loss cannot be a qdisc.  The relay accepts TCP
connections and forwards each to ``target``; every chunk read in either direction is held for the
one-way ``delay_s`` and, with probability 1 - (1 - loss)^segments (segments of ``MSS`` bytes), for one
retransmission timeout ``rto_s`` more: a lost segment is what TCP turns loss into, a stall of the
stream until the retransmission, with everything behind it waiting (in-order delivery).  The RNG is
seeded, so a run's stalls are reproducible given the same chunks.

``rate_bps`` (optional) paces the writes, and ``backlog_bytes`` bounds what the relay holds per
direction: beyond it the relay stops reading, so the sender feels the link through TCP flow control.
With ``rcvbuf`` small the kernel buffers stay small too, as a link's queue would be.

Run ``python tests/system/link_relay.py --listen HOST:PORT --target HOST:PORT [--delay S] [--loss P]
[--seed N] [--rate BPS]``: prints ``relaying`` when listening and, on SIGTERM, one JSON line of counts.
"""
from __future__ import annotations

import argparse
import json
import math
import random
import signal
import socket
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass

MSS = 1448  # TCP payload bytes per segment on a 1500-byte MTU link
CHUNK = 4096  # read size [bytes]: a few segments, so loss and pacing stay fine-grained
LINUX_RTO_MIN_S = 0.2


@dataclass(frozen=True)
class LinkModel:
    """One-way ``delay_s`` [s], per-segment ``loss`` probability, stall ``rto_s`` [s] per lost segment
    (Linux: RTT + its 200 ms minimum when the RTT is steady), optional ``rate_bps`` [bit/s]."""
    delay_s: float = 0.0
    loss: float = 0.0
    rto_s: float | None = None
    rate_bps: float | None = None
    backlog_bytes: int | None = None
    rcvbuf: int | None = None
    seed: int = 0

    @property
    def stall_s(self) -> float:
        return self.rto_s if self.rto_s is not None else 2 * self.delay_s + LINUX_RTO_MIN_S

    def __post_init__(self) -> None:
        if self.delay_s < 0 or not 0 <= self.loss < 1:
            raise ValueError(f'LinkModel: delay_s {self.delay_s} must be >= 0 and loss {self.loss} in [0, 1)')
        if self.rate_bps is not None and not self.rate_bps > 0:
            raise ValueError(f'LinkModel: rate_bps {self.rate_bps} must be positive')


class Direction:
    """One direction of one connection: a reader thread filling a delay line, a writer emptying it."""

    def __init__(self, src: socket.socket, dst: socket.socket, model: LinkModel, rng: random.Random,
                 counts: dict[str, int], lock: threading.Lock) -> None:
        self.src, self.dst, self.model, self.rng = src, dst, model, rng
        self.counts, self.lock = counts, lock
        self.line: deque[tuple[float, bytes]] = deque()
        self.held = 0  # bytes in the delay line
        self.eof = False
        self.cond = threading.Condition()
        self.threads = [threading.Thread(target=self._read, daemon=True),
                        threading.Thread(target=self._write, daemon=True)]
        for thread in self.threads:
            thread.start()

    def _read(self) -> None:
        last_release = 0.0
        try:
            while True:
                with self.cond:
                    while self.model.backlog_bytes is not None and self.held >= self.model.backlog_bytes:
                        self.cond.wait()
                chunk = self.src.recv(CHUNK)
                if not chunk:
                    break
                segments = math.ceil(len(chunk) / MSS)
                lost = self.rng.random() < 1.0 - (1.0 - self.model.loss) ** segments
                # in order: a chunk never overtakes the one before it (a stall holds what follows)
                release = max(time.monotonic() + self.model.delay_s + (self.model.stall_s if lost else 0.0),
                              last_release)
                last_release = release
                with self.lock:
                    self.counts['bytes'] += len(chunk)
                    self.counts['stalls'] += lost
                with self.cond:
                    self.line.append((release, chunk))
                    self.held += len(chunk)
                    self.cond.notify_all()
        except OSError:
            pass
        with self.cond:
            self.eof = True
            self.cond.notify_all()

    def _write(self) -> None:
        next_send = 0.0
        try:
            while True:
                with self.cond:
                    while not self.line and not self.eof:
                        self.cond.wait()
                    if not self.line:
                        break
                    release, chunk = self.line[0]
                start = max(release, next_send)
                wait = start - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                self.dst.sendall(chunk)
                if self.model.rate_bps is not None:
                    next_send = start + 8 * len(chunk) / self.model.rate_bps  # idle time earns no credit
                with self.cond:
                    self.line.popleft()
                    self.held -= len(chunk)
                    self.cond.notify_all()
        except OSError:
            pass
        for sock in (self.dst, self.src):
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass


class Relay:
    """Listens on ``listen`` (host, port); each connection is relayed to ``target`` through ``model``."""

    def __init__(self, listen: tuple[str, int], target: tuple[str, int], model: LinkModel) -> None:
        self.target, self.model = target, model
        self.rng = random.Random(model.seed)  # one RNG for all connections, seeded: reproducible stalls
        self.lock = threading.Lock()
        self.counts = {'connections': 0, 'bytes': 0, 'stalls': 0}
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if model.rcvbuf:
            # before listen(): an accepted socket inherits it, with the window scale it implies
            self.server.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, model.rcvbuf)
        self.server.bind(listen)
        self.server.listen()
        self.address = self.server.getsockname()
        self.sockets: list[socket.socket] = []
        self.directions: list[Direction] = []
        self.thread = threading.Thread(target=self._accept, daemon=True)
        self.thread.start()

    def _accept(self) -> None:
        while True:
            try:
                client, _ = self.server.accept()
            except OSError:
                return
            try:
                upstream = socket.create_connection(self.target, timeout=5.0)
            except OSError:
                client.close()
                continue
            upstream.settimeout(None)
            for sock in (client, upstream):
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                if self.model.rcvbuf:
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, self.model.rcvbuf)
            with self.lock:
                self.counts['connections'] += 1
                self.sockets += [client, upstream]
                self.directions += [Direction(client, upstream, self.model, self.rng, self.counts, self.lock),
                                    Direction(upstream, client, self.model, self.rng, self.counts, self.lock)]

    def close(self) -> None:
        self.server.close()
        with self.lock:
            sockets = list(self.sockets)
        for sock in sockets:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            sock.close()
        self.thread.join(timeout=2.0)
        for direction in self.directions:
            for thread in direction.threads:
                thread.join(timeout=2.0)


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(':')
    return host, int(port)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--listen', type=_address, required=True, metavar='HOST:PORT')
    parser.add_argument('--target', type=_address, required=True, metavar='HOST:PORT')
    parser.add_argument('--delay', type=float, default=0.0, help='one-way delay [s]')
    parser.add_argument('--loss', type=float, default=0.0, help='per-segment loss probability')
    parser.add_argument('--rate', type=float, default=None, help='rate [bit/s] (default: not paced)')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    model = LinkModel(delay_s=args.delay, loss=args.loss, rate_bps=args.rate, seed=args.seed)
    relay = Relay(args.listen, args.target, model)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    print(f'relaying {args.listen[0]}:{relay.address[1]} -> {args.target[0]}:{args.target[1]} '
          f'(delay {model.delay_s} s, loss {model.loss}, stall {model.stall_s:.3f} s, seed {model.seed})',
          flush=True)
    stop.wait()
    with relay.lock:
        counts = dict(relay.counts)
    relay.close()
    print(json.dumps(counts), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
