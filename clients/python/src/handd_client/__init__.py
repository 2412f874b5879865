"""A Python client of handd, the daemon of a compliant robot hand.

    from handd_client import Client

    with Client("http://127.0.0.1:7400") as c:
        print(c.health().version)
        c.enable()
        cal = c.calibrate(0, 0, duration_s=10)
        with c.stream(["estimate"], fingers=[0], rate_hz=100) as s:
            for m in s:
                print(m.data.force_magnitude)

:class:`Client` is blocking, :class:`AsyncClient` its asyncio twin; both
raise :class:`HanddError` subclasses carrying the API's error ``code``.
"""

from .client import AsyncClient, Client, cylinder, stream_url, to_json
from .errors import (
    BadRequest, Conflict, HanddError, JobCancelled, JobFailed, JobTimeout, MethodNotAllowed,
    NotFound, PayloadTooLarge, ProtocolError, RequestTimeout, ServerError, ServiceUnavailable,
    StreamError, Unauthorized, UnsupportedMediaType, Unsolvable, error_from_body,
)
from .models import *  # noqa: F403
from .models import __all__ as _models_all
from .stream import AsyncStream, Stream, StreamClosed

__version__ = "0.1.0"

__all__ = [
    "Client", "AsyncClient", "Stream", "AsyncStream", "cylinder", "stream_url", "to_json",
    "HanddError", "BadRequest", "Unauthorized", "NotFound", "MethodNotAllowed", "RequestTimeout",
    "Conflict", "PayloadTooLarge", "UnsupportedMediaType", "Unsolvable", "ServiceUnavailable",
    "ServerError", "JobFailed", "JobCancelled", "JobTimeout", "StreamError", "StreamClosed",
    "ProtocolError", "error_from_body", *_models_all,
]
