"""Exceptions: every refusal of the daemon carries the API's stable `code`.

The daemon answers an error as ``{"error": {"code", "message"}}`` with an
HTTP status; :func:`error_from_response` turns that into an instance of the
subclass for the status (``NotFound`` for 404, ``Conflict`` for 409, ...),
all of them :class:`HanddError`. A job that ends ``failed`` raises
:class:`JobFailed` with the job's own error code, a refused WebSocket request
:class:`StreamError` with the code of the ``error`` message.
"""

from __future__ import annotations

import json
from typing import Any


class HanddError(Exception):
    """An error answer of the daemon.

    ``status`` is the HTTP status (``None`` where there is none: a failed job,
    a refused stream request), ``code`` the API's machine-readable code
    (``not_found``, ``estopped``, ...; ``None`` when the answer was not the
    API's error body), ``message`` what to fix, for people.
    """

    def __init__(self, status: int | None, code: str | None, message: str):
        super().__init__(status, code, message)
        self.status = status
        self.code = code
        self.message = message

    def __str__(self) -> str:
        head = f"{self.status} " if self.status is not None else ""
        return f"{head}{self.code or 'error'}: {self.message}"


class BadRequest(HanddError):
    """400: ``invalid_request``."""


class Unauthorized(HanddError):
    """401: ``unauthorized`` (missing or wrong token)."""


class NotFound(HanddError):
    """404: ``not_found`` (unknown id) or ``unknown_route``."""


class MethodNotAllowed(HanddError):
    """405: ``method_not_allowed``."""


class RequestTimeout(HanddError):
    """408: ``body_timeout``."""


class Conflict(HanddError):
    """409: the daemon's state forbids the request (``not_enabled``,
    ``estopped``, ``busy``, ``needs_arm``, ``job_finished``, ...)."""


class PayloadTooLarge(HanddError):
    """413: ``payload_too_large``."""


class UnsupportedMediaType(HanddError):
    """415: ``unsupported_media_type``."""


class Unsolvable(HanddError):
    """422: ``unsolvable`` (well-formed data that admit no answer)."""


class ServiceUnavailable(HanddError):
    """503: ``too_many_connections`` or ``too_many_sessions``; see
    ``retry_after`` (seconds, or ``None``)."""

    retry_after: float | None = None


class ServerError(HanddError):
    """Any 5xx but 503 (the daemon documents a 5xx as a bug)."""


class JobFailed(HanddError):
    """A job ended ``failed``: ``code`` and ``message`` are the job's
    ``error``; ``job`` is the whole job record (its ``result`` may hold what
    the job found before it failed)."""

    def __init__(self, job: Any):
        err = job.error
        super().__init__(None, err.code if err else None, err.message if err else "job failed")
        self.job = job

    def __str__(self) -> str:
        return f"job {self.job.id} ({self.job.kind}) failed: {self.code}: {self.message}"


class JobCancelled(HanddError):
    """A job ended ``cancelled`` (an e-stop, a disable, a cancel request, an
    expired lease); ``message`` is the job's message."""

    def __init__(self, job: Any):
        super().__init__(None, "cancelled", job.message or "cancelled")
        self.job = job

    def __str__(self) -> str:
        return f"job {self.job.id} ({self.job.kind}) was cancelled: {self.message}"


class JobTimeout(HanddError):
    """Waiting for a job took longer than the caller's ``timeout``; the job
    was asked to cancel."""

    def __init__(self, job_id: int, timeout: float):
        super().__init__(None, "timeout", f"job {job_id} did not end within {timeout} s")
        self.job_id = job_id


class StreamError(HanddError):
    """The stream refused a request (an ``{"op": "error"}`` message):
    ``request`` is the op refused (``subscribe``, ``command``, ...)."""

    def __init__(self, code: str | None, message: str, request: str | None = None):
        super().__init__(None, code, message)
        self.request = request


class ProtocolError(HanddError):
    """The daemon answered something this client cannot read (not JSON, a
    frame out of protocol)."""

    def __init__(self, message: str):
        super().__init__(None, None, message)


_BY_STATUS: dict[int, type[HanddError]] = {
    400: BadRequest,
    401: Unauthorized,
    404: NotFound,
    405: MethodNotAllowed,
    408: RequestTimeout,
    409: Conflict,
    413: PayloadTooLarge,
    415: UnsupportedMediaType,
    422: Unsolvable,
    503: ServiceUnavailable,
}


def error_class(status: int) -> type[HanddError]:
    """The exception class for an HTTP status."""
    if status in _BY_STATUS:
        return _BY_STATUS[status]
    if status >= 500:
        return ServerError
    return HanddError


def error_from_body(status: int, body: bytes | str, headers: Any = None) -> HanddError:
    """The exception for an error answer: the API's ``{"error": {"code",
    "message"}}`` when the body is that, else ``code`` ``None`` and the body's
    text as the message."""
    text = body.decode("utf-8", "replace") if isinstance(body, (bytes, bytearray)) else body
    code: str | None = None
    message = text.strip() or f"HTTP {status}"
    try:
        value = json.loads(text)
    except ValueError:
        value = None
    if isinstance(value, dict) and isinstance(value.get("error"), dict):
        err = value["error"]
        if isinstance(err.get("code"), str):
            code = err["code"]
        if isinstance(err.get("message"), str):
            message = err["message"]
    exc = error_class(status)(status, code, message)
    if isinstance(exc, ServiceUnavailable) and headers is not None:
        ra = headers.get("retry-after")
        try:
            exc.retry_after = float(ra) if ra is not None else None
        except ValueError:
            exc.retry_after = None
    return exc
