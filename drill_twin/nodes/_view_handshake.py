"""A thin handshake shim in front of foxglove-sdk: clients that offer ``foxglove.websocket.v1``.

foxglove-sdk 0.30 accepts only the subprotocol ``foxglove.sdk.v1`` (HTTP 400 otherwise), the
protocol that Foxglove's ``@foxglove/ws-protocol`` 0.8 client, foxglove_bridge-era tools and
Lichtblick still offer as ``foxglove.websocket.v1`` (the same messages under the old name). The
shim listens on the view's address and port and relays each TCP connection to the SDK's server on
a loopback port of its own. In the opening HTTP request it rewrites an offered
``foxglove.websocket.v1`` to ``foxglove.sdk.v1``, and in the server's answer the selected name
back to the one the client offered (a WebSocket client refuses a subprotocol it did not offer);
every byte after the handshake passes unchanged. A client that offers ``foxglove.sdk.v1`` is
relayed untouched.
"""
from __future__ import annotations

import re
import socket
import threading
from typing import Optional

__all__ = ['SubprotocolShim', 'SDK_SUBPROTOCOL', 'LEGACY_SUBPROTOCOL']

SDK_SUBPROTOCOL = 'foxglove.sdk.v1'
LEGACY_SUBPROTOCOL = 'foxglove.websocket.v1'
_HEAD_LIMIT = 64 * 1024     # [bytes] longest HTTP head read before giving up on a connection
_CHUNK = 256 * 1024         # [bytes] relay buffer
_HANDSHAKE_TIMEOUT = 10.0   # [s] wall: a client that sends no complete request head is dropped
_PROTOCOL = re.compile(rb'^(sec-websocket-protocol[ \t]*:)([^\r\n]*)\r\n',
                       re.IGNORECASE | re.MULTILINE)


def _read_head(sock: socket.socket) -> Optional[bytes]:
    r"""Read up to the end of an HTTP head (``\r\n\r\n``); it and what followed, or None."""
    data = b''
    while b'\r\n\r\n' not in data:
        if len(data) > _HEAD_LIMIT:
            return None
        chunk = sock.recv(4096)
        if not chunk:
            return None
        data += chunk
    return data


def offered_to_sdk(head: bytes) -> tuple[bytes, bool]:
    """Rewrite a request head that offers only the legacy name; (head, rewritten)."""
    offered = [p.strip() for m in _PROTOCOL.finditer(head) for p in m.group(2).split(b',')]
    if SDK_SUBPROTOCOL.encode() in offered or LEGACY_SUBPROTOCOL.encode() not in offered:
        return head, False
    return _PROTOCOL.sub(lambda m: m.group(1) + b' ' + SDK_SUBPROTOCOL.encode() + b'\r\n',
                         head, count=1), True


def selected_to_legacy(head: bytes) -> bytes:
    """Name the legacy subprotocol in the server's answer where it selected the SDK's."""
    return _PROTOCOL.sub(lambda m: (m.group(1) + b' ' + LEGACY_SUBPROTOCOL.encode() + b'\r\n'
                                    if m.group(2).strip() == SDK_SUBPROTOCOL.encode()
                                    else m.group(0)), head, count=1)


def _pipe(src: socket.socket, dst: socket.socket) -> None:
    """Copy `src` to `dst` until either end closes; then close both."""
    try:
        while True:
            data = src.recv(_CHUNK)
            if not data:
                break
            dst.sendall(data)
    except OSError:
        pass
    finally:
        for sock in (src, dst):
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            sock.close()


class SubprotocolShim:
    """Listen on (host, port) and relay every connection to ``upstream_port`` on loopback.

    Parameters
    ----------
    host : str
        Address to bind (the view's ``view_address``).
    port : int
        Port to bind; 0 picks a free one (`port` tells which).
    upstream_port : int
        The SDK server's port on 127.0.0.1.

    Raises
    ------
    OSError
        If the address and port cannot be bound.
    """

    def __init__(self, host: str, port: int, upstream_port: int) -> None:
        self._upstream = ('127.0.0.1', int(upstream_port))
        self._listener = socket.create_server((host, int(port)), backlog=16)
        self.port = self._listener.getsockname()[1]
        self.connections = 0   # accepted so far
        self.rewritten = 0     # of which offered only foxglove.websocket.v1
        self._closed = False
        self._thread = threading.Thread(target=self._accept, name='view-shim', daemon=True)
        self._thread.start()

    def _accept(self) -> None:
        while not self._closed:
            try:
                client, _ = self._listener.accept()
            except OSError:   # closed by `stop`
                return
            self.connections += 1
            threading.Thread(target=self._relay, args=(client,), daemon=True,
                             name='view-shim-relay').start()

    def _relay(self, client: socket.socket) -> None:
        upstream = None
        try:
            client.settimeout(_HANDSHAKE_TIMEOUT)
            head = _read_head(client)
            if head is None:
                client.close()
                return
            end = head.index(b'\r\n\r\n') + 4
            request, rewritten = offered_to_sdk(head[:end])
            head = request + head[end:]
            self.rewritten += rewritten
            upstream = socket.create_connection(self._upstream, timeout=_HANDSHAKE_TIMEOUT)
            upstream.sendall(head)
            answer = _read_head(upstream)
            if answer is None:
                raise OSError('no answer from the server')
            if rewritten:
                end = answer.index(b'\r\n\r\n') + 4
                answer = selected_to_legacy(answer[:end]) + answer[end:]
            client.sendall(answer)
            client.settimeout(None)
            upstream.settimeout(None)
            for sock in (client, upstream):   # small frames go out at once (no Nagle delay)
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        except OSError:
            for sock in (client, upstream):
                if sock is not None:
                    sock.close()
            return
        threading.Thread(target=_pipe, args=(upstream, client), daemon=True,
                         name='view-shim-down').start()
        _pipe(client, upstream)

    def stop(self) -> None:
        """Stop accepting (relayed connections end when the server behind them stops)."""
        self._closed = True
        try:
            self._listener.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self._listener.close()
