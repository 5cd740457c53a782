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

Refusals in our words (``refusals``): the SDK answers a request for a capability the server does not
offer with a status message of its own (``Server does not support parameters capability``); given a
mapping of such messages to ours, the front reads the SDK's side of a connection as WebSocket frames
(after the handshake: frame headers only, every binary frame's payload passed on unread) and replaces
the message of a status it maps (:class:`StatusRewriter`).  Without one, nothing after the handshake
is read.
"""
from __future__ import annotations

import asyncio
import json
import socket
import struct
import threading

SDK_SUBPROTOCOL = 'foxglove.sdk.v1'
LEGACY_SUBPROTOCOL = 'foxglove.websocket.v1'
_PROTOCOL_HEADER = b'sec-websocket-protocol'
_END_OF_HEAD = b'\r\n\r\n'
_CHUNK = 1 << 16
_HEAD_LIMIT = 1 << 16   # an HTTP head longer than this is no WebSocket handshake: the connection is closed
_TEXT_LIMIT = 1 << 22   # a text frame of the SDK's longer than this is passed on unread (no status is)
_OP_TEXT = 0x1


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


def _frame(first_byte: int, payload: bytes) -> bytes:
    """An unmasked WebSocket frame (a server's) with first byte ``first_byte`` and ``payload``."""
    n = len(payload)
    if n < 126:
        return bytes([first_byte, n]) + payload
    if n < 1 << 16:
        return bytes([first_byte, 126]) + struct.pack('>H', n) + payload
    return bytes([first_byte, 127]) + struct.pack('>Q', n) + payload


class StatusRewriter:
    """Reads the server's side of a WebSocket connection (after its handshake) frame by frame and
    replaces the ``message`` of each status whose message is a key of ``refusals`` by its value; every
    other frame is passed on as it came (binary payloads unread).  :meth:`feed` takes bytes as they
    arrive and returns the bytes to send on."""

    def __init__(self, refusals: dict[str, str]) -> None:
        self.refusals = refusals
        self._buffer = b''
        self._passing = 0   # payload bytes of the current frame still to pass on unread

    def _status(self, payload: bytes) -> bytes:
        try:
            msg = json.loads(payload)
        except ValueError:
            return payload
        if not isinstance(msg, dict) or msg.get('op') != 'status' or msg.get('message') not in self.refusals:
            return payload
        return json.dumps({**msg, 'message': self.refusals[msg['message']]}, separators=(',', ':')).encode()

    def feed(self, data: bytes) -> bytes:
        buf, out = self._buffer + data, []
        while buf:
            if self._passing:
                n = min(self._passing, len(buf))
                out.append(buf[:n])
                buf, self._passing = buf[n:], self._passing - n
                continue
            if len(buf) < 2:
                break
            size, start = buf[1] & 0x7F, 2
            if size >= 126:
                start = 4 if size == 126 else 10
                if len(buf) < start:
                    break
                size = struct.unpack('>H' if start == 4 else '>Q', buf[2:start])[0]
            start += 4 if buf[1] & 0x80 else 0   # a server's frames are not masked; passed on if one is
            fin_text = (buf[0] & 0x8F) == (0x80 | _OP_TEXT) and not (buf[0] & 0x70) and not (buf[1] & 0x80)
            if fin_text and size <= _TEXT_LIMIT:
                if len(buf) < start + size:
                    break
                payload = buf[start:start + size]
                rewritten = self._status(payload)
                out.append(buf[:start + size] if rewritten is payload else _frame(buf[0], rewritten))
                buf = buf[start + size:]
            else:
                if len(buf) < start:
                    break
                out.append(buf[:start])
                buf, self._passing = buf[start:], size
        self._buffer = buf
        return b''.join(out)


async def _copy(reader: asyncio.StreamReader, writer: asyncio.StreamWriter,
                rewrite: StatusRewriter | None = None) -> None:
    """Copy (through ``rewrite`` if given) until end of stream or an error, then close ``writer`` (which
    ends the opposite copy too)."""
    try:
        while data := await reader.read(_CHUNK):
            writer.write(rewrite.feed(data) if rewrite is not None else data)
            await writer.drain()
    except OSError:
        pass
    finally:
        writer.close()


class WebSocketFront:
    """Listens on (``host``, ``port``) at construction (OSError if it cannot: the caller names it) and
    relays each connection to the SDK's server on 127.0.0.1:``upstream_port``, on a thread of its own;
    ``refusals``: the SDK's status messages to say in other words (:class:`StatusRewriter`; None: the
    SDK's side is copied unread after the handshake).  :meth:`stop` closes the listener and every
    connection."""

    def __init__(self, host: str, port: int, upstream_port: int, refusals: dict[str, str] | None = None) -> None:
        self._refusals = refusals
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
            answer = await sdk_reader.readuntil(_END_OF_HEAD)
            client_writer.write(answer_for_client(answer) if rename else answer)
            upgraded = answer.split(b' ', 2)[1:2] == [b'101']
            rewrite = StatusRewriter(self._refusals) if self._refusals and upgraded else None
            await asyncio.gather(_copy(client_reader, sdk_writer), _copy(sdk_reader, client_writer, rewrite))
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
