"""Helpers for the web view: headless Chromium (Debian's chromium package) loading a page, and a
process whose output lines are read with bounded waits. Used by test_web_view.py and by
scripts/web-view-screenshot.sh (which writes docs/web-view.png)."""

import os
import queue
import re
import shutil
import socket
import subprocess
import tempfile
import time
import threading
from pathlib import Path

CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
# No network beyond the page, no GPU, no profile left behind (a fresh --user-data-dir each time).
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# Virtual time the page gets to connect its websocket and draw what arrives (not wall-clock time:
# headless Chromium fast-forwards idle time).
VIRTUAL_TIME_BUDGET_MS = 3000
CHROMIUM_TIMEOUT_S = 60


def chromium_available() -> bool:
    return Path(CHROMIUM).exists() or shutil.which(CHROMIUM) is not None


def chromium(url: str, *extra: str) -> str:
    """Runs headless Chromium on url with extra flags; returns its stdout (the DOM with --dump-dom)."""
    with tempfile.TemporaryDirectory(prefix="propsonar-chromium-") as profile:
        proc = subprocess.run(
            [
                CHROMIUM,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={profile}",
                f"--virtual-time-budget={VIRTUAL_TIME_BUDGET_MS}",
                *extra,
                url,
            ],
            capture_output=True,
            timeout=CHROMIUM_TIMEOUT_S,
        )
    if proc.returncode != 0:
        raise RuntimeError(f"chromium exited {proc.returncode}: {proc.stderr.decode(errors='replace')[-2000:]}")
    return proc.stdout.decode(errors="replace")


def dump_until(url: str, done, timeout_s: float = 10.0) -> str:
    """The page's DOM once `done(dom)` holds: the page is loaded again until it does (each load
    gets the server's latest snapshot; what refreshes periodically, such as the link counters,
    shows up within its period), or until timeout_s has passed, when the last DOM is returned."""
    deadline = time.monotonic() + timeout_s
    while True:
        dom = chromium(url, "--dump-dom")
        if done(dom) or time.monotonic() > deadline:
            return dom


def shown(dom: str, element_id: str) -> str | None:
    """The text of the element with element_id in a dumped DOM."""
    m = re.search(rf'id="{element_id}"[^>]*>([^<]*)<', dom)
    return m.group(1) if m else None


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Lines:
    """A stream's lines on a queue, read by a thread: waits are bounded, nothing sleeps."""

    def __init__(self, stream):
        self.queue: queue.Queue = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._pump, args=(stream,), daemon=True).start()

    def _pump(self, stream):
        for raw in iter(stream.readline, b""):
            self.queue.put(raw.decode(errors="replace").rstrip("\n"))
        self.queue.put(None)

    def wait_for(self, predicate, timeout_s: float = 60.0) -> str:
        """The first line (from now on) matching predicate; fails on end of stream or timeout."""
        while True:
            line = self.queue.get(timeout=timeout_s)
            if line is None:
                raise AssertionError(f"stream ended; lines so far: {self.seen[-20:]}")
            self.seen.append(line)
            if predicate(line):
                return line


def raw_pcm_of(wav: bytes) -> bytes:
    """The sample bytes of a WAV's data chunk."""
    at = 12
    while at + 8 <= len(wav):
        size = int.from_bytes(wav[at + 4 : at + 8], "little")
        if wav[at : at + 4] == b"data":
            return wav[at + 8 : at + 8 + size]
        at += 8 + size + (size & 1)
    raise ValueError("no data chunk")


class ListeningSensor:
    """`propsonar listen -` on raw PCM with the web view, stdin held open after the audio so the
    page can be loaded once every estimate is out (the records on stdout say when)."""

    def __init__(self, binary: Path, wav: Path, port: int, extra=()):
        env = dict(os.environ, RUST_LOG="warn", NO_COLOR="1")
        self.proc = subprocess.Popen(
            [
                str(binary), "listen", "-", "--sample-format", "s16le", "--channels", "2",
                "--rate", "44100", "--web", f"127.0.0.1:{port}", *extra,
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=env,
        )
        self.records = Lines(self.proc.stdout)
        self.log = Lines(self.proc.stderr)
        self.proc.stdin.write(raw_pcm_of(wav.read_bytes()))
        self.proc.stdin.flush()

    def wait_for_time(self, time_s: float):
        """Returns once the record at time_s of audio is out (and so published to the page)."""
        self.records.wait_for(lambda l: l[:1].isdigit() and float(l.split(",")[0]) >= time_s)

    def close(self) -> int:
        self.proc.stdin.close()
        return self.proc.wait(timeout=60)
