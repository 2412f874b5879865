"""The live daemon of the integration tests.

``HANDD_BIN`` names the handd binary. The fixture starts it on a free
loopback port (``--listen 127.0.0.1:0``, the port read from its
``handd listening on URL`` line) with a temporary data directory and a
token, and stops it by its PID at the end. Without ``HANDD_BIN`` the
integration tests are skipped, unless ``HANDD_REQUIRE_DAEMON=1`` (as in
scripts/test.sh), which makes that an error.
"""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

TOKEN = "python-client-token-0123456789"


@dataclass
class Daemon:
    url: str
    token: str
    pid: int
    data_dir: Path


def _start(binary: str, data_dir: Path) -> tuple[subprocess.Popen, str]:
    out = open(data_dir / "stdout", "w+")
    err = open(data_dir / "stderr", "w")
    proc = subprocess.Popen(
        [binary, "--listen", "127.0.0.1:0", "--data-dir", str(data_dir / "data"), "--token", TOKEN],
        stdout=out, stderr=err, stdin=subprocess.DEVNULL)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        out.seek(0)
        for line in out.read().splitlines():
            if line.startswith("handd listening on "):
                return proc, line.removeprefix("handd listening on ").strip()
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    proc.kill()
    proc.wait()
    raise RuntimeError(f"handd did not start: {(data_dir / 'stderr').read_text()[-2000:]}")


@pytest.fixture(scope="session")
def daemon() -> Iterator[Daemon]:
    binary = os.environ.get("HANDD_BIN")
    if not binary:
        if os.environ.get("HANDD_REQUIRE_DAEMON") == "1":
            pytest.fail("HANDD_REQUIRE_DAEMON=1 but HANDD_BIN is not set")
        pytest.skip("HANDD_BIN is not set: no daemon to test against")
    with tempfile.TemporaryDirectory(prefix="handd-py-") as tmp:
        data_dir = Path(tmp)
        proc, url = _start(binary, data_dir)
        try:
            yield Daemon(url, TOKEN, proc.pid, data_dir)
        finally:
            os.kill(proc.pid, signal.SIGTERM)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait()
