"""A Foxglove WebSocket client (ws-protocol v1) written against the published protocol, not the SDK's:
the live view's test and the viewer benchmark read foxglove_node's server with it.

Protocol: JSON ``serverInfo`` and ``advertise`` from the server, a JSON ``subscribe`` from the client,
binary MESSAGE_DATA frames (opcode 1, subscription id u32, log time u64 [ns], payload; little endian);
requests of the caller's (:meth:`FoxgloveWsClient.send`: ``getParameters``, ``setParameters``, ...) and
the server's JSON answers to them (``parameterValues``, ``status``).
foxglove-sdk 0.30 serves it under the subprotocol ``foxglove.sdk.v1``; the Foxglove app asks for both.
"""
from __future__ import annotations

import asyncio
import json
import queue
import struct
import threading
import time
from dataclasses import dataclass
from typing import Callable, Sequence

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
MESSAGE_DATA = 1
ANSWERS = ('parameterValues', 'status')   # the server's JSON messages kept in FoxgloveWsClient.answers


@dataclass(frozen=True)
class Received:
    """One MESSAGE_DATA frame: its advertised channel, log time [ns], payload and wall time of arrival [s]."""

    channel: dict
    log_time_ns: int
    payload: bytes
    wall_s: float


class FoxgloveWsClient(threading.Thread):
    """Connects to ws://127.0.0.1:``port`` once ``port`` is set, asking for ``subprotocols``, subscribes to
    every advertised channel that ``wanted`` accepts, keeps every frame; ``stop`` ends it, ``error`` holds
    what ended it early."""

    def __init__(self, port: int | None = None, wanted: Callable[[dict], bool] = lambda channel: True,
                 subprotocols: Sequence[str] = SUBPROTOCOLS) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.wanted = wanted
        self.subprotocols = list(subprotocols)   # what the handshake asks for (older clients: the former name)
        self.stop = threading.Event()
        self.subscribed = threading.Event()   # set at the first subscribe sent
        self.server_info: dict = {}
        self.channels: dict[int, dict] = {}   # every advertised channel by id
        self.subprotocol: str | None = None
        self.received: list[Received] = []
        self.answers: list[dict] = []   # the server's parameterValues and status messages, in order
        self.error: BaseException | None = None
        self._outbox: queue.Queue[dict] = queue.Queue()

    def send(self, message: dict) -> None:
        """Send a JSON message (e.g. ``{'op': 'getParameters', 'parameterNames': [], 'id': 'a'}``) once
        connected (within 0.2 s of it); the answers arrive in :attr:`answers`."""
        self._outbox.put(message)

    def answer(self, predicate: Callable[[dict], bool], timeout_s: float) -> dict | None:
        """The first of :attr:`answers` ``predicate`` accepts, waiting up to ``timeout_s`` of wall time."""
        deadline = time.monotonic() + timeout_s
        while True:
            found = next((a for a in list(self.answers) if predicate(a)), None)
            if found is not None or time.monotonic() > deadline or not self.is_alive():
                return found
            time.sleep(0.05)

    def run(self) -> None:
        try:
            asyncio.run(self._session())
        except BaseException as exc:  # reported by the caller
            self.error = exc

    async def _session(self) -> None:
        from tornado.websocket import websocket_connect
        while self.port is None and not self.stop.is_set():
            await asyncio.sleep(0.05)
        conn = await websocket_connect(f'ws://127.0.0.1:{self.port}', subprotocols=self.subprotocols)
        self.subprotocol = conn.selected_subprotocol
        subscriptions: dict[int, dict] = {}
        while not self.stop.is_set():
            while not self._outbox.empty():
                await conn.write_message(json.dumps(self._outbox.get()))
            try:
                frame = await asyncio.wait_for(conn.read_message(), 0.2)
            except asyncio.TimeoutError:
                continue
            if frame is None:
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg['op'] == 'serverInfo':
                    self.server_info = msg
                elif msg['op'] in ANSWERS:
                    self.answers.append(msg)
                elif msg['op'] == 'advertise':
                    new = []
                    for ch in msg['channels']:
                        self.channels[ch['id']] = ch
                        if self.wanted(ch):
                            subscriptions[len(subscriptions) + 1] = ch
                            new.append({'id': len(subscriptions), 'channelId': ch['id']})
                    await conn.write_message(json.dumps({'op': 'subscribe', 'subscriptions': new}))
                    self.subscribed.set()
            else:
                op, sub, log_time = struct.unpack_from('<BIQ', frame)
                if op == MESSAGE_DATA:
                    self.received.append(Received(subscriptions[sub], log_time, bytes(frame[13:]), time.time()))
        conn.close()
