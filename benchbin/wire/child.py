"""A child process spoken to in frames over its stdin/stdout, with deadlines.

The child leads a session, and so a process group, of its own. Ending it SIGKILLs that whole group
whether or not the child itself still runs (a child that exited may have left processes behind,
holding its stdout open or just running on), then reaps the child: nothing it started outlives it,
unless it left the group on purpose (``setsid``). Its stderr is drained by a thread into a bounded
tail that error messages quote. Writes and reads are non-blocking and bounded by a deadline, so a
child that stops reading or never answers costs at most the timeout; ending it afterwards waits at
most ``END_S`` more (its group dies at once, so its pipes close at once), so a failed call takes its
limit and a fraction of a second, not more. Every failure raises ``ChildFailed`` with a message meant
for the user; the caller kills the child then. Everything quoted from the child (its stderr tail,
what it wrote on stdout) goes through its ``Redactor`` (``child_env``) first, so no secret of
benchbin's that the child came by is quoted.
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

from .child_env import Redactor
from .policy_pipe import LENGTH, MAX_REPLY_BYTES, ReplyError, decode_reply, preview

_TAIL_BYTES = 4096
_CHUNK = 1 << 20
_PIPE_BYTES = 1 << 20
END_S = 0.2  # after a failed call's deadline, the most that ending the child waits (reap, pipes, stderr)
_EXIT_WAIT_S = (0.1, 1.0)  # after the child closed its pipe: the least and most to wait for it to exit


def _widen_pipe(fd: int) -> int | None:
    """Grow the request pipe to 1 MiB where Linux allows it (a 7.7 MB six-view request then takes
    ~8 wake-ups of the child instead of ~120: 4.4-4.9 ms per call instead of 11-12 ms, measured with
    ``bench/perf/bench_subprocess.py --views 6`` against the same with ``--pipe-bytes 65536``).
    Speed only: the protocol is the same at any size. Returns the pipe's size (None: unknown)."""
    if not hasattr(fcntl, "F_SETPIPE_SZ"):
        return None
    try:
        fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, _PIPE_BYTES)
    except OSError:  # above /proc/sys/fs/pipe-max-size for this user: the default size stays
        pass
    return fcntl.fcntl(fd, fcntl.F_GETPIPE_SZ)


def _kill_group(proc: subprocess.Popen, wait_s: float = 1.0) -> bool:
    """SIGKILL every process of the child's group, also when the child itself has exited, then reap the
    child (waiting at most ``wait_s``: one stuck in the kernel is reaped later by ``subprocess``'s own
    clean-up). True: some process of the group was still there to kill.

    The group is named by the child's pid; Linux hands that number to no new process while a member
    of the group lives, and once none does ``killpg`` finds nothing (unless the pid numbers wrapped
    around in between and a new process leads a group of that number: the window is the time from
    the child's end to this call)."""
    alive = proc.poll() is None
    try:
        os.killpg(proc.pid, signal.SIGKILL)
        hit = True
    except ProcessLookupError:  # the group is empty: the child and all it started have ended
        hit = False
    except PermissionError:  # no member could be signalled (macOS: a group of zombies only)
        hit = alive
        if alive:
            proc.kill()
    try:
        proc.wait(wait_s)
    except subprocess.TimeoutExpired:
        pass
    return hit


class _Tail:
    """The last ~4 KiB of a stream (and the chunk before, so a secret cut at the tail's start can be
    redacted whole), filled by a daemon thread that holds no reference to the Child (so a Child nobody
    holds is garbage-collected, and its finalizer kills the process)."""

    def __init__(self, stream, name: str):
        self._chunks: collections.deque = collections.deque()
        self._len = 0
        self._dropped = False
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
                        self._dropped = True
        except (OSError, ValueError):  # the stream was closed under us: the child is being ended
            pass

    def data(self) -> tuple[bytes, bool]:
        """(what is kept, at least the last 4 KiB; whether the stream's start was dropped)."""
        with self._lock:
            return b"".join(self._chunks), self._dropped


class ChildFailed(Exception):
    """The child exited, timed out or broke the framing. ``timed_out`` tells a timeout apart."""

    def __init__(self, message: str, timed_out: bool = False):
        self.timed_out = timed_out
        super().__init__(message)


class Child:
    """``command`` run with exactly ``env`` (None: benchbin's environment) in ``cwd``; ``redactor``
    cleans what is quoted from it (None: only the rig token's current value is redacted)."""

    def __init__(
        self, command: list[str], env: dict | None = None, cwd: str | None = None, redactor: Redactor | None = None
    ):
        self.command = list(command)
        self.redactor = redactor if redactor is not None else Redactor()
        self.proc = subprocess.Popen(
            self.command,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=env,
            cwd=cwd,
            bufsize=0,
            start_new_session=True,
        )
        self._in = self.proc.stdin.fileno()
        self._out = self.proc.stdout.fileno()
        os.set_blocking(self._in, False)
        os.set_blocking(self._out, False)
        self.pipe_bytes = _widen_pipe(self._in)
        self._buf = bytearray()
        self._eof = False
        self._tail = _Tail(self.proc.stderr, f"benchbin-child-{self.proc.pid}-stderr")
        # garbage-collected or at exit without kill(): its group is killed all the same, never orphans
        self._end = weakref.finalize(self, _kill_group, self.proc)

    # -- what is quoted from the child --------------------------------------------------------------
    def stderr_tail(self, wait_s: float = 0.0) -> str:
        """The last ~4 KiB the child wrote to stderr, redacted (``wait_s``: wait that long for the
        stream to end)."""
        if wait_s:
            self._tail.thread.join(wait_s)
        data, dropped = self._tail.data()
        text = self.redactor.text(data.decode("utf-8", "replace"), cut_start=dropped)
        return text[-_TAIL_BYTES:].rstrip()

    def _preview(self, data: bytes, cut_end: bool = True) -> str:
        """``preview`` of bytes read from stdout, redacted (``cut_end``: more may have followed)."""
        return preview(self.redactor.binary(bytes(data), cut_end=cut_end))

    # -- state --------------------------------------------------------------------------------------
    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def exit_description(self, wait_s: float = _EXIT_WAIT_S[1]) -> str:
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

    def _exit_wait(self, deadline: float) -> float:
        """How long to wait for a child that closed its pipe to exit: until ``deadline``, within bounds."""
        lo, hi = _EXIT_WAIT_S
        return min(hi, max(lo, deadline - time.monotonic()))

    def _left_open(self, pipe: str) -> str:
        """For a timeout: the truth when the child itself has exited and a process it started holds
        its ``pipe`` open (so the end of the stream never came); "" while the child runs."""
        if self.proc.poll() is None:
            return ""
        return f"the child {self.exit_description(0)} but a process it started kept its {pipe} open"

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
                why = self._left_open("stdin") or "the child stopped reading its stdin"
                raise ChildFailed(
                    f"timed out after {limit} writing {what} ({pos} of {len(view)} bytes taken: {why})", timed_out=True
                )
            readable, writable, _ = select.select([] if self._eof else [self._out], [self._in], [], left)
            if readable:
                self._read_some()
            if writable:
                try:
                    pos += os.write(self._in, view[pos : pos + _CHUNK])
                except BrokenPipeError:
                    raise ChildFailed(
                        f"the child {self.exit_description(self._exit_wait(deadline))} while benchbin wrote {what}"
                    ) from None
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
            if self._eof:  # all the child wrote: nothing was cut off its end
                got = (
                    f" after {len(self._buf) + start} byte(s) of it: {self._preview(self._buf, cut_end=False)}"
                    if self._buf or start
                    else ""
                )
                raise ChildFailed(
                    f"the child {self.exit_description(self._exit_wait(deadline))} before it answered {what}{got}"
                )
            left = deadline - time.monotonic()
            if left <= 0:
                gone = self._left_open("stdout")
                got = (
                    f"; {len(self._buf) + start} byte(s) of a reply came: {self._preview(self._buf)}"
                    if self._buf or start
                    else ""
                )
                raise ChildFailed(
                    f"timed out after {limit} waiting for the reply to {what}{f' ({gone})' if gone else ''}{got}",
                    timed_out=True,
                )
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
            raise ReplyError(
                f"the reply to {what} is not a frame: its length prefix says {n} bytes (over the "
                f"{MAX_REPLY_BYTES}-byte limit); the child wrote {self._preview(head + bytes(self._buf))}"
                ". Only frames may go to stdout: write logs to stderr"
            )
        return decode_reply(self._read_exact(n, deadline, what, limit, LENGTH.size), redact=self.redactor.binary)

    # -- ending -------------------------------------------------------------------------------------
    def kill(self, until: float | None = None) -> bool:
        """SIGKILL the child's whole process group (also when the child itself has exited), reap the
        child and close the pipes. The waits end by ``until`` (time.monotonic: the failed call's
        deadline; None: now), but no sooner than ``END_S`` from now and no later than 1 s from now.
        True: some process of the group was still there to kill. Once killed, a second call only
        closes what is still open."""
        now = time.monotonic()
        end = now + min(_EXIT_WAIT_S[1], max(END_S, (until if until is not None else now) - now))
        hit = False
        if self._end.detach() is not None:  # neither kill() nor the finalizer has run
            hit = _kill_group(self.proc, max(0.0, end - time.monotonic()))
        self._close_pipes(end)
        return hit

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

    def _close_pipes(self, end: float) -> None:
        """Close stdin and stdout; wait until ``end`` at most for stderr to end, then close it."""
        for stream in (self.proc.stdin, self.proc.stdout):
            try:
                stream.close()
            except OSError:
                pass
        self._tail.thread.join(max(0.0, end - time.monotonic()))
        try:
            self.proc.stderr.close()
        except OSError:
            pass
