"""A front for the Foxglove SDK's WebSocket server that also accepts the protocol's former name.

foxglove-sdk (0.30) accepts a WebSocket handshake only for the subprotocol ``foxglove.sdk.v1`` and
answers HTTP 400 to any other; the clients of ws-protocol (its npm client by default, Lichtblick before
it learnt the new name, roslibjs-foxglove) ask for ``foxglove.websocket.v1``, the same protocol (the
same JSON and binary messages) under its former name.  The SDK has no option for it, so this front
listens on the public address instead of the SDK: it reads the client's handshake request, names the
subprotocol as the SDK wants it when the client asked for the former name only (and names it back in
the SDK's answer, as the client checks it), then copies bytes both ways unread.  A client asking for
``foxglove.sdk.v1`` (the Foxglove app, recent Lichtblick) is passed through unchanged, its handshake
included; so is one asking for neither name, which gets the SDK's own answer (HTTP 400).

Back-pressure is TCP's: a direction is read only once its last chunk was written, so a slow client
fills the SDK's own per-client queue (which drops the oldest data as it does without the front).
"""
from __future__ import annotations

import asyncio
import socket
import threading

SDK_SUBPROTOCOL = 'foxglove.sdk.v1'
LEGACY_SUBPROTOCOL = 'foxglove.websocket.v1'
_PROTOCOL_HEADER = b'sec-websocket-protocol'
_END_OF_HEAD = b'\r\n\r\n'
_CHUNK = 1 << 16
_HEAD_LIMIT = 1 << 16   # an HTTP head longer than this is no WebSocket handshake: the connection is closed


def _header_name(line: bytes) -> bytes:
    return line.split(b':', 1)[0].strip().lower()


def offered_subprotocols(head: bytes) -> list[str]:
    """The subprotocols a handshake request asks for, in its order (every Sec-WebSocket-Protocol line)."""
    out = []
    for line in head.split(b'\r\n')[1:]:
        if _header_name(line) == _PROTOCOL_HEADER and b':' in line:
            out += [t.strip() for t in line.split(b':', 1)[1].decode('latin-1').split(',') if t.strip()]
    return out


def _with_protocol(head: bytes, name: str) -> bytes:
    """``head`` (request or response, ending in a blank line) with one Sec-WebSocket-Protocol line: ``name``."""
    lines = [line for line in head[:-len(_END_OF_HEAD)].split(b'\r\n') if _header_name(line) != _PROTOCOL_HEADER]
    lines.insert(1, b'Sec-WebSocket-Protocol: ' + name.encode('latin-1'))
    return b'\r\n'.join(lines) + _END_OF_HEAD


def needs_rename(head: bytes) -> bool:
    """Whether a handshake request asks for the former name and not the SDK's (the SDK would refuse it)."""
    offered = offered_subprotocols(head)
    return LEGACY_SUBPROTOCOL in offered and SDK_SUBPROTOCOL not in offered


def request_for_sdk(head: bytes) -> bytes:
    return _with_protocol(head, SDK_SUBPROTOCOL)


def answer_for_client(head: bytes) -> bytes:
    """The SDK's answer to a renamed request, naming the subprotocol as the client asked for it; an
    answer that accepted no subprotocol (a refusal) is left as it is."""
    return _with_protocol(head, LEGACY_SUBPROTOCOL) if offered_subprotocols(head) else head


async def _copy(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    """Copy until end of stream or an error, then close ``writer`` (which ends the opposite copy too)."""
    try:
        while data := await reader.read(_CHUNK):
            writer.write(data)
            await writer.drain()
    except OSError:
        pass
    finally:
        writer.close()


class WebSocketFront:
    """Listens on (``host``, ``port``) at construction (OSError if it cannot: the caller names it) and
    relays each connection to the SDK's server on 127.0.0.1:``upstream_port``, on a thread of its own;
    :meth:`stop` closes the listener and every connection."""

    def __init__(self, host: str, port: int, upstream_port: int) -> None:
        self._socket = socket.create_server((host, port))
        self.port: int = self._socket.getsockname()[1]
        self._upstream_port = upstream_port
        self._loop = asyncio.new_event_loop()
        self._writers: set[asyncio.StreamWriter] = set()
        self._relays: set[asyncio.Task] = set()
        self._started = threading.Event()
        self._thread = threading.Thread(target=self._run, name='ws-front', daemon=True)
        self._thread.start()
        self._started.wait()

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        self._server = self._loop.run_until_complete(asyncio.start_server(self._relay, sock=self._socket,
                                                                               limit=_HEAD_LIMIT))
        self._started.set()
        self._loop.run_forever()

    async def _relay(self, client_reader: asyncio.StreamReader, client_writer: asyncio.StreamWriter) -> None:
        self._writers.add(client_writer)
        task = asyncio.current_task()
        if task is not None:
            self._relays.add(task)
            task.add_done_callback(self._relays.discard)
        try:
            head = await client_reader.readuntil(_END_OF_HEAD)
            rename = needs_rename(head)
            sdk_reader, sdk_writer = await asyncio.open_connection('127.0.0.1', self._upstream_port)
        except (OSError, asyncio.IncompleteReadError, asyncio.LimitOverrunError):
            client_writer.close()
            self._writers.discard(client_writer)
            return
        self._writers.add(sdk_writer)
        try:
            sdk_writer.write(request_for_sdk(head) if rename else head)
            if rename:
                client_writer.write(answer_for_client(await sdk_reader.readuntil(_END_OF_HEAD)))
            await asyncio.gather(_copy(client_reader, sdk_writer), _copy(sdk_reader, client_writer))
        except (OSError, asyncio.IncompleteReadError, asyncio.LimitOverrunError):
            pass
        finally:
            for writer in (client_writer, sdk_writer):
                writer.close()
                self._writers.discard(writer)

    async def _close(self) -> None:
        self._server.close()
        for writer in list(self._writers):
            writer.close()
        if self._relays:   # each ends once its connections are closed
            await asyncio.wait(list(self._relays), timeout=2)

    def stop(self) -> None:
        """Close the listener and every connection, then end the thread."""
        if self._loop.is_closed():
            return
        asyncio.run_coroutine_threadsafe(self._close(), self._loop).result(timeout=5)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5)
        self._loop.close()
