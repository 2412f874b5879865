"""The WebSocket stream ``/v1/stream``: hello, subscribe, then messages.

:class:`Stream` (blocking, an iterator) and :class:`AsyncStream` (an async
iterator) connect, read the daemon's ``hello``, send one ``subscribe`` and
wait for ``subscribed`` (a refusal raises :class:`StreamError` with its
code), then yield every data message (``EstimateMessage``,
``StatusMessage``, ...), splitting frames that batch several messages.
``dropped`` notices are yielded too when ``include_dropped`` is set.
"""

from __future__ import annotations

import collections
import json
from collections.abc import Iterable, Sequence
from typing import Any

from websockets.exceptions import ConnectionClosed, ConnectionClosedOK, InvalidStatus

from .errors import HanddError, ProtocolError, StreamError, error_from_body
from .models import (
    Dropped, ErrorMessage, EstimateMessage, Hello, JobMessage, JointsMessage, RawMessage,
    SimTruthMessage, StatusMessage, StreamMessage, Subscribed, parse_message,
)

_DATA = (EstimateMessage, JointsMessage, RawMessage, SimTruthMessage, StatusMessage, JobMessage)

#: Frames up to this size are accepted (a batch of many messages).
MAX_FRAME = 16 * 1024 * 1024


class StreamClosed(HanddError):
    """The daemon closed the stream with an error (``code`` ``closed``; the
    WebSocket close code and reason are in ``message``)."""

    def __init__(self, exc: ConnectionClosed):
        rcvd = exc.rcvd
        what = f"{rcvd.code} {rcvd.reason}".strip() if rcvd else "no close frame"
        super().__init__(None, "closed", f"the stream closed: {what}")


def subscribe_request(topics: str | Iterable[str], fingers: Sequence[int] | None,
                      rate_hz: float | None, request_id: Any = 1) -> dict[str, Any]:
    """The ``subscribe`` message (``fingers`` ``None``: all; ``rate_hz``
    ``None``: the full sensor rate)."""
    msg: dict[str, Any] = {"op": "subscribe", "id": request_id,
                           "topics": [topics] if isinstance(topics, str) else list(topics)}
    if fingers is not None:
        msg["fingers"] = list(fingers)
    if rate_hz is not None:
        msg["rate_hz"] = rate_hz
    return msg


def _decode(frame: str | bytes) -> list[StreamMessage]:
    try:
        value = json.loads(frame)
    except ValueError as e:
        raise ProtocolError(f"the stream sent a frame that is not JSON: {e}") from None
    try:
        return [parse_message(m) for m in (value if isinstance(value, list) else [value])]
    except ValueError as e:
        raise ProtocolError(f"the stream sent a message out of protocol: {e}") from None


def _headers(token: str | None) -> dict[str, str] | None:
    return {"Authorization": f"Bearer {token}"} if token else None


def _refused(e: InvalidStatus) -> HanddError:
    r = e.response
    return error_from_body(r.status_code, r.body or b"", r.headers)


class _Base:
    hello: Hello
    subscribed: Subscribed

    def __init__(self, url: str, token: str | None, topics: str | Iterable[str],
                 fingers: Sequence[int] | None, rate_hz: float | None,
                 include_dropped: bool, open_timeout: float | None):
        self.url = url
        self._token = token
        self._subscribe = subscribe_request(topics, fingers, rate_hz)
        self._include_dropped = include_dropped
        self._open_timeout = open_timeout
        self._pending: collections.deque[StreamMessage] = collections.deque()

    def _pick(self) -> StreamMessage | None:
        """The next message to yield from the pending ones, else ``None``."""
        while self._pending:
            m = self._pending.popleft()
            if isinstance(m, _DATA):
                return m
            if isinstance(m, Dropped) and self._include_dropped:
                return m
            if isinstance(m, ErrorMessage):
                raise StreamError(m.code, m.message, m.request)
        return None

    def _control(self, want: type) -> Any | None:
        while self._pending:
            m = self._pending.popleft()
            if isinstance(m, want):
                return m
            if isinstance(m, ErrorMessage):
                raise StreamError(m.code, m.message, m.request)
            if want is Hello:
                raise ProtocolError(f"expected hello first, got {m!r}")
        return None


class Stream(_Base):
    """A blocking iterator over the messages of one subscription. Use it in
    a ``with`` block (or call :meth:`close`) to close the connection.
    ``hello`` and ``subscribed`` are the daemon's answers."""

    def __init__(self, url: str, token: str | None, topics: str | Iterable[str],
                 fingers: Sequence[int] | None = None, rate_hz: float | None = None, *,
                 include_dropped: bool = False, open_timeout: float | None = 10,
                 recv_timeout: float | None = None):
        super().__init__(url, token, topics, fingers, rate_hz, include_dropped, open_timeout)
        from websockets.sync.client import connect

        self._recv_timeout = recv_timeout
        try:
            # Entered as a context manager: the form every websockets
            # version since 13 supports without a warning.
            self._ws = connect(url, additional_headers=_headers(token),
                               open_timeout=open_timeout, max_size=MAX_FRAME).__enter__()
        except InvalidStatus as e:
            raise _refused(e) from None
        try:
            self.hello = self._wait(Hello)
            self._ws.send(json.dumps(self._subscribe))
            self.subscribed = self._wait(Subscribed)
        except BaseException:
            self.close()
            raise

    def _fill(self) -> None:
        self._pending.extend(_decode(self._ws.recv(timeout=self._recv_timeout)))

    def _wait(self, want: type) -> Any:
        while True:
            m = self._control(want)
            if m is not None:
                return m
            try:
                self._fill()
            except ConnectionClosed as e:
                raise StreamClosed(e) from None

    def __iter__(self) -> Stream:
        return self

    def __next__(self) -> StreamMessage:
        while True:
            m = self._pick()
            if m is not None:
                return m
            try:
                self._fill()
            except ConnectionClosedOK:
                raise StopIteration from None
            except ConnectionClosed as e:
                raise StreamClosed(e) from None

    def close(self) -> None:
        self._ws.close()

    def __enter__(self) -> Stream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class AsyncStream(_Base):
    """An async iterator over the messages of one subscription. It connects
    on ``async with`` (or the first ``async for`` step); ``async with``
    closes it at the end."""

    def __init__(self, url: str, token: str | None, topics: str | Iterable[str],
                 fingers: Sequence[int] | None = None, rate_hz: float | None = None, *,
                 include_dropped: bool = False, open_timeout: float | None = 10):
        super().__init__(url, token, topics, fingers, rate_hz, include_dropped, open_timeout)
        self._ws: Any = None

    async def open(self) -> AsyncStream:
        """Connects, reads hello, subscribes (idempotent)."""
        if self._ws is not None:
            return self
        from websockets.asyncio.client import connect

        try:
            self._ws = await connect(self.url, additional_headers=_headers(self._token),
                                     open_timeout=self._open_timeout, max_size=MAX_FRAME)
        except InvalidStatus as e:
            raise _refused(e) from None
        try:
            self.hello = await self._wait(Hello)
            await self._ws.send(json.dumps(self._subscribe))
            self.subscribed = await self._wait(Subscribed)
        except BaseException:
            await self.close()
            raise
        return self

    async def _wait(self, want: type) -> Any:
        while True:
            m = self._control(want)
            if m is not None:
                return m
            try:
                self._pending.extend(_decode(await self._ws.recv()))
            except ConnectionClosed as e:
                raise StreamClosed(e) from None

    def __aiter__(self) -> AsyncStream:
        return self

    async def __anext__(self) -> StreamMessage:
        await self.open()
        while True:
            m = self._pick()
            if m is not None:
                return m
            try:
                self._pending.extend(_decode(await self._ws.recv()))
            except ConnectionClosedOK:
                raise StopAsyncIteration from None
            except ConnectionClosed as e:
                raise StreamClosed(e) from None

    async def close(self) -> None:
        if self._ws is not None:
            await self._ws.close()

    async def __aenter__(self) -> AsyncStream:
        return await self.open()

    async def __aexit__(self, *exc: object) -> None:
        await self.close()
