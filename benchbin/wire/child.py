"""A child process spoken to in frames over its stdin/stdout, with deadlines.

The child runs in a session of its own (so killing it kills what it started too); its stderr is
drained by a thread into a bounded tail that error messages quote. Writes and reads are
non-blocking and bounded by a deadline, so a child that stops reading or never answers costs at
most the timeout. Every failure raises ``ChildFailed`` with a message meant for the user; the
caller kills the child then.
"""

from __future__ import annotations

import collections
import fcntl
import os
import select
import signal
import subprocess
import threading
import time
import weakref

from .policy_pipe import LENGTH, MAX_REPLY_BYTES, ReplyError, decode_reply, preview

_TAIL_BYTES = 4096
_CHUNK = 1 << 20
_PIPE_BYTES = 1 << 20


def _widen_pipe(fd: int) -> int | None:
    """Grow the request pipe to 1 MiB where Linux allows it (a 7.7 MB six-view request then takes
    ~8 wake-ups of the child instead of ~120: 4.4-4.9 ms per call instead of 11-12 ms, measured with
    ``bench/bench_subprocess.py --views 6`` against the same with ``--pipe-bytes 65536``).
    Speed only: the protocol is the same at any size. Returns the pipe's size (None: unknown)."""
    if not hasattr(fcntl, "F_SETPIPE_SZ"):
        return None
    try:
        fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, _PIPE_BYTES)
    except OSError:  # above /proc/sys/fs/pipe-max-size for this user: the default size stays
        pass
    return fcntl.fcntl(fd, fcntl.F_GETPIPE_SZ)


def _kill_session(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            proc.kill()
        proc.wait()


class _Tail:
    """The last ~4 KiB of a stream, filled by a daemon thread that holds no reference to the Child
    (so a Child nobody holds is garbage-collected, and its finalizer kills the process)."""

    def __init__(self, stream, name: str):
        self._chunks: collections.deque = collections.deque()
        self._len = 0
        self._lock = threading.Lock()
        self.thread = threading.Thread(target=self._drain, args=(stream,), name=name, daemon=True)
        self.thread.start()

    def _drain(self, stream) -> None:
        try:
            for chunk in iter(lambda: stream.read(4096), b""):
                with self._lock:
                    self._chunks.append(chunk)
                    self._len += len(chunk)
                    while self._len - len(self._chunks[0]) >= _TAIL_BYTES:
                        self._len -= len(self._chunks.popleft())
        except (OSError, ValueError):  # the stream was closed under us: the child is being ended
            pass

    def text(self) -> str:
        with self._lock:
            data = b"".join(self._chunks)[-_TAIL_BYTES:]
        return data.decode("utf-8", "replace").rstrip()


class ChildFailed(Exception):
    """The child exited, timed out or broke the framing. ``timed_out`` tells a timeout apart."""

    def __init__(self, message: str, timed_out: bool = False):
        self.timed_out = timed_out
        super().__init__(message)


class Child:
    def __init__(self, command: list[str], env: dict | None = None, cwd: str | None = None):
        self.command = list(command)
        self.proc = subprocess.Popen(self.command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, env=env, cwd=cwd, bufsize=0,
                                     start_new_session=True)
        self._in = self.proc.stdin.fileno()
        self._out = self.proc.stdout.fileno()
        os.set_blocking(self._in, False)
        os.set_blocking(self._out, False)
        self.pipe_bytes = _widen_pipe(self._in)
        self._buf = bytearray()
        self._eof = False
        self._tail = _Tail(self.proc.stderr, f"benchbin-child-{self.proc.pid}-stderr")
        weakref.finalize(self, _kill_session, self.proc)  # garbage-collected or at exit: never an orphan

    # -- stderr -------------------------------------------------------------------------------------
    def stderr_tail(self, wait_s: float = 0.0) -> str:
        """The last ~4 KiB the child wrote to stderr (``wait_s``: wait that long for the stream to end)."""
        if wait_s:
            self._tail.thread.join(wait_s)
        return self._tail.text()

    # -- state --------------------------------------------------------------------------------------
    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def exit_description(self, wait_s: float = 1.0) -> str:
        try:
            rc = self.proc.wait(wait_s)
        except subprocess.TimeoutExpired:
            return "closed its end of the pipe but is still running"
        if rc < 0:
            try:
                return f"was killed by {signal.Signals(-rc).name}"
            except ValueError:
                return f"was killed by signal {-rc}"
        return f"exited with code {rc}"

    # -- frames -------------------------------------------------------------------------------------
    def send(self, data: bytes, deadline: float, what: str, limit: str) -> None:
        """Write all of ``data`` before ``deadline`` (time.monotonic; ``limit`` says which limit that is,
        for the message), reading stdout meanwhile so a
        child that writes while benchbin writes cannot deadlock the two."""
        view = memoryview(data)
        pos = 0
        while pos < len(view):
            left = deadline - time.monotonic()
            if left <= 0:
                raise ChildFailed(f"timed out after {limit} writing {what} ({pos} of {len(view)} bytes "
                                  "taken: the child stopped reading its stdin)", timed_out=True)
            readable, writable, _ = select.select([] if self._eof else [self._out], [self._in], [], left)
            if readable:
                self._read_some()
            if writable:
                try:
                    pos += os.write(self._in, view[pos:pos + _CHUNK])
                except BrokenPipeError:
                    raise ChildFailed(f"the child {self.exit_description()} while benchbin wrote {what}") from None
                except BlockingIOError:
                    pass

    def _read_some(self) -> None:
        try:
            chunk = os.read(self._out, 65536)
        except BlockingIOError:
            return
        if chunk:
            self._buf += chunk
        else:
            self._eof = True

    def _read_exact(self, n: int, deadline: float, what: str, limit: str, start: int) -> bytes:
        while len(self._buf) < n:
            if self._eof:
                got = f" after {len(self._buf) + start} byte(s) of it: {preview(self._buf)}" if self._buf or start else ""
                raise ChildFailed(f"the child {self.exit_description()} before it answered {what}{got}")
            left = deadline - time.monotonic()
            if left <= 0:
                got = (f"; {len(self._buf) + start} byte(s) of a reply came: {preview(self._buf)}"
                       if self._buf or start else "")
                raise ChildFailed(f"timed out after {limit} waiting for the reply to {what}{got}",
                                  timed_out=True)
            if select.select([self._out], [], [], left)[0]:
                self._read_some()
        out = bytes(self._buf[:n])
        del self._buf[:n]
        return out

    def recv(self, deadline: float, what: str, limit: str) -> dict:
        """The next frame, decoded. Raises ChildFailed (exit, timeout) or ReplyError (not a frame)."""
        head = self._read_exact(LENGTH.size, deadline, what, limit, 0)
        (n,) = LENGTH.unpack(head)
        if n > MAX_REPLY_BYTES:
            self._read_some()
            raise ReplyError(f"the reply to {what} is not a frame: its length prefix says {n} bytes (over the "
                             f"{MAX_REPLY_BYTES}-byte limit); the child wrote {preview(head + bytes(self._buf))}. "
                             "Only frames may go to stdout: write logs to stderr")
        return decode_reply(self._read_exact(n, deadline, what, limit, LENGTH.size))

    # -- ending -------------------------------------------------------------------------------------
    def kill(self) -> None:
        """SIGKILL the child's whole session and reap it."""
        _kill_session(self.proc)
        self._close_pipes()

    def close(self, bye: bytes | None = None, grace_s: float = 2.0) -> None:
        """Say ``bye`` (if given), close its stdin, give it ``grace_s`` to exit, then kill it."""
        if self.proc.poll() is None and bye is not None:
            try:
                self.send(bye, time.monotonic() + grace_s, "bye", f"{grace_s:g} s")
            except ChildFailed:
                pass
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            pass
        self.kill()

    def _close_pipes(self) -> None:
        for stream in (self.proc.stdin, self.proc.stdout):
            try:
                stream.close()
            except OSError:
                pass
        self._tail.thread.join(1.0)
        try:
            self.proc.stderr.close()
        except OSError:
            pass
