"""Runner-side transports to an IUT adapter [IUT-002], [IUT-006].

:class:`ProcessIut` starts the adapter as a command in its own process group
and talks NDJSON over its standard input and output; a reader thread turns
output lines into a queue so every request can wait with a timeout, and a
second thread keeps the tail of standard error as evidence.
:class:`TcpIut` connects to an adapter already listening on a TCP port.

Both expose :meth:`Iut.request` (one request, one validated response, or an
:class:`IutFailure`) and :meth:`Iut.restart` (kill and start again, or
reconnect).  A hung or crashed adapter costs one case, not the run.
"""

from __future__ import annotations

import collections
import os
import queue
import shlex
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import Any

from .protocol import MAX_LINE, PROTOCOL_VERSION, ProtocolError, decode_line, encode_line, major, validate_request, validate_response

__all__ = ["DEFAULT_REQUEST_TIMEOUT", "Iut", "IutCrashed", "IutFailure", "IutTimeout", "LocalIut", "ProcessIut", "TcpIut", "parse_hostport"]

DEFAULT_REQUEST_TIMEOUT = 5.0
#: how long a (re)started adapter has to answer ``hello``: starting a process
#: can take longer than answering a request
DEFAULT_START_TIMEOUT = 20.0
_EOF = object()
_TooLong = object()
#: the tail of an adapter's standard error kept as evidence [IUT-040]
_STDERR_LINES = 40
_STDERR_WIDTH = 2000


class IutFailure(Exception):
    """The adapter failed: the case in progress is ERROR [IUT-006]."""

    kind = "protocol"

    def __init__(self, message: str, rule: str = "IUT-006") -> None:
        super().__init__(message)
        self.rule = rule
        #: the tail of the adapter's standard error when it failed to start
        self.stderr = ""


class IutTimeout(IutFailure):
    kind = "timeout"


class IutCrashed(IutFailure):
    kind = "crash"


class Iut:
    """What the runner needs from a transport."""

    description = "iut"

    def __init__(self, request_timeout: float = DEFAULT_REQUEST_TIMEOUT) -> None:
        self.request_timeout = request_timeout
        self.start_timeout = max(DEFAULT_START_TIMEOUT, request_timeout)
        self._next_id = 1
        self.hello: dict[str, Any] | None = None
        self.restarts = 0

    # -- transport hooks -------------------------------------------------------
    def _open(self) -> None:
        raise NotImplementedError

    def _send(self, data: bytes) -> None:
        raise NotImplementedError

    def _recv(self, timeout: float) -> bytes:
        """One line, or raise IutTimeout / IutCrashed."""
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def stderr_tail(self) -> str:
        return ""

    # -- the protocol ----------------------------------------------------------
    @property
    def capabilities(self) -> frozenset[str]:
        return frozenset(self.hello["capabilities"]) if self.hello else frozenset()

    def start(self) -> dict[str, Any]:
        """Open the transport and say hello [IUT-010]; returns the hello answer.
        A failure carries the tail of the adapter's standard error."""
        try:
            self._open()
            self._next_id = 1
            answer = self.request("hello", timeout=self.start_timeout, version=PROTOCOL_VERSION)
            if not answer["ok"]:
                raise IutFailure(f"hello refused: {answer['error'].get('message', '')}", "IUT-010")
            if major(answer["version"]) != major(PROTOCOL_VERSION):
                raise IutFailure(f"adapter speaks protocol {answer['version']}, the runner {PROTOCOL_VERSION}", "IUT-010")
        except IutFailure as exc:
            exc.stderr = self.stderr_tail()
            raise
        self.hello = answer
        return answer

    def restart(self) -> dict[str, Any]:
        self.restarts += 1
        self.close()
        return self.start()

    def request(self, op: str, timeout: float | None = None, **fields: Any) -> dict[str, Any]:
        """Send one request and return its validated response (``ok`` may be false)."""
        msg = {"id": self._next_id, "op": op, **fields}
        self._next_id += 1
        validate_request(msg)
        limit = self.request_timeout if timeout is None else timeout
        self._send(encode_line(msg))
        line = self._recv(max(limit, 0.001))
        try:
            return validate_response(decode_line(line), msg)
        except ProtocolError as exc:
            raise IutFailure(f"bad response to {op}: {exc.detail}", exc.rule) from None

    def shutdown(self) -> None:
        """Ask the adapter to stop, then close (best effort) [IUT-019]."""
        try:
            self.request("shutdown", timeout=2.0)
        except (IutFailure, OSError):
            pass
        self.close()


def _kill_group(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is not None:
        return
    try:
        if os.name == "posix":
            os.killpg(proc.pid, signal.SIGKILL)
        else:  # pragma: no cover
            proc.kill()
    except (ProcessLookupError, PermissionError):
        pass
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:  # pragma: no cover
        pass


class ProcessIut(Iut):
    """An adapter started as a command; NDJSON over stdin/stdout [IUT-002]."""

    def __init__(
        self,
        command: str | list[str],
        request_timeout: float = DEFAULT_REQUEST_TIMEOUT,
        cwd: str | None = None,
        env: dict[str, str] | None = None,
    ) -> None:
        super().__init__(request_timeout)
        self.argv = shlex.split(command) if isinstance(command, str) else list(command)
        if not self.argv:
            raise ValueError("empty IUT command")
        self.description = " ".join(shlex.quote(a) for a in self.argv)
        self.cwd = cwd
        self.env = env
        self._proc: subprocess.Popen[bytes] | None = None
        self._lines: queue.Queue[Any] = queue.Queue()
        self._stderr: collections.deque[str] = collections.deque(maxlen=_STDERR_LINES)
        self._readers: list[threading.Thread] = []

    def _open(self) -> None:
        self._lines = queue.Queue()
        self._stderr = collections.deque(maxlen=_STDERR_LINES)
        try:
            self._proc = subprocess.Popen(
                self.argv,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                cwd=self.cwd,
                env=self.env,
                start_new_session=(os.name == "posix"),
            )
        except FileNotFoundError:
            raise IutCrashed(f"cannot start IUT: {self.argv[0]}: command not found", "IUT-002") from None
        except OSError as exc:
            raise IutCrashed(f"cannot start IUT {self.argv[0]}: {exc.strerror}", "IUT-002") from None
        proc, lines, tail = self._proc, self._lines, self._stderr

        def read_out() -> None:
            # A line is read with a bound: past MAX_LINE octets without a line
            # feed the adapter broke the protocol [IUT-040]; the reader stops
            # (the runner kills the adapter), never buffering more.
            stream = proc.stdout
            assert stream is not None
            try:
                while True:
                    line = stream.readline(MAX_LINE + 1)
                    if not line:
                        break
                    if len(line) > MAX_LINE:
                        lines.put(_TooLong)
                        return
                    lines.put(line)
            except (OSError, ValueError):  # the stream was closed under us
                pass
            lines.put(_EOF)

        def read_err() -> None:
            # Logs are evidence, kept as a bounded tail: at most _STDERR_LINES
            # lines of at most _STDERR_WIDTH characters each [IUT-040].
            stream = proc.stderr
            assert stream is not None
            cut = False
            try:
                while True:
                    chunk = stream.readline(_STDERR_WIDTH)
                    if not chunk:
                        break
                    if cut:  # the rest of a line already shown cut
                        cut = not chunk.endswith(b"\n")
                        continue
                    text = chunk.decode("utf-8", "replace").rstrip("\n")
                    if not chunk.endswith(b"\n"):
                        text += " [line cut]"
                        cut = True
                    tail.append(text)
            except (OSError, ValueError):
                pass

        self._readers = [threading.Thread(target=read_out, daemon=True), threading.Thread(target=read_err, daemon=True)]
        for t in self._readers:
            t.start()

    def _send(self, data: bytes) -> None:
        proc = self._proc
        if proc is None or proc.stdin is None:
            raise IutCrashed("IUT is not running")
        try:
            proc.stdin.write(data)
            proc.stdin.flush()
        except (BrokenPipeError, OSError):
            raise IutCrashed(self._exit_text("IUT closed its input")) from None

    def _exit_text(self, what: str) -> str:
        proc = self._proc
        code = None
        if proc is not None:
            try:
                code = proc.wait(timeout=0.5)
            except subprocess.TimeoutExpired:
                code = None
        return what if code is None else f"{what} (exit status {code})"

    def _recv(self, timeout: float) -> bytes:
        try:
            item = self._lines.get(timeout=timeout)
        except queue.Empty:
            raise IutTimeout(f"no response within {timeout:.3g} s") from None
        if item is _EOF:
            raise IutCrashed(self._exit_text("IUT closed its output"))
        if item is _TooLong:
            raise IutFailure(f"response line longer than {MAX_LINE} octets", "IUT-040")
        return item  # type: ignore[no-any-return]

    def stderr_tail(self) -> str:
        proc = self._proc
        if proc is not None and proc.poll() is not None and len(self._readers) == 2:
            self._readers[1].join(timeout=1.0)  # an exited adapter: read its last words
        else:
            time.sleep(0.01)  # let the stderr reader catch up with a dying process
        return "\n".join(self._stderr)

    def close(self) -> None:
        proc = self._proc
        if proc is None:
            return
        try:
            if proc.stdin:
                proc.stdin.close()
        except OSError:
            pass
        try:
            proc.wait(timeout=0.5)
        except subprocess.TimeoutExpired:
            pass
        _kill_group(proc)
        # The readers end at end of file once the process group is gone;
        # closing a stream while its reader is inside readline() races in
        # CPython's buffered I/O (a thread traceback), so wait for them first.
        for t in self._readers:
            t.join(timeout=2.0)
        self._readers = []
        for stream in (proc.stdout, proc.stderr):
            try:
                if stream:
                    stream.close()
            except OSError:
                pass
        self._proc = None

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid


def parse_hostport(text: str, allow_zero: bool = False) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not (0 if allow_zero else 1) <= int(port) < 65536:
        raise ValueError(f"expected HOST:PORT, got {text!r}")
    return host.strip("[]"), int(port)


class TcpIut(Iut):
    """An adapter already listening on TCP; NDJSON both ways [IUT-002].
    A restart is a reconnect: the runner cannot restart a remote process."""

    def __init__(self, host: str, port: int, request_timeout: float = DEFAULT_REQUEST_TIMEOUT, connect_timeout: float = 5.0) -> None:
        super().__init__(request_timeout)
        self.host, self.port = host, port
        self.connect_timeout = connect_timeout
        self.description = f"tcp://{host}:{port}"
        self._sock: socket.socket | None = None
        self._buf = b""

    def _open(self) -> None:
        self._buf = b""
        deadline = time.monotonic() + self.connect_timeout
        while True:
            try:
                self._sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout)
                return
            except OSError as exc:
                if time.monotonic() >= deadline:
                    raise IutCrashed(f"cannot connect to {self.host}:{self.port}: {exc.strerror or exc}", "IUT-002") from None
                time.sleep(0.05)

    def _send(self, data: bytes) -> None:
        if self._sock is None:
            raise IutCrashed("not connected")
        try:
            self._sock.sendall(data)
        except OSError as exc:
            raise IutCrashed(f"connection lost: {exc.strerror or exc}") from None

    def _recv(self, timeout: float) -> bytes:
        if self._sock is None:
            raise IutCrashed("not connected")
        deadline = time.monotonic() + timeout
        while b"\n" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise IutTimeout(f"no response within {timeout:.3g} s")
            self._sock.settimeout(left)
            try:
                chunk = self._sock.recv(65536)
            except socket.timeout:
                raise IutTimeout(f"no response within {timeout:.3g} s") from None
            except OSError as exc:
                raise IutCrashed(f"connection lost: {exc.strerror or exc}") from None
            if not chunk:
                raise IutCrashed("adapter closed the connection")
            self._buf += chunk
            if b"\n" not in self._buf and len(self._buf) > MAX_LINE:
                self._buf = b""
                raise IutFailure(f"response line longer than {MAX_LINE} octets", "IUT-040")
        line, _, self._buf = self._buf.partition(b"\n")
        return line + b"\n"

    def close(self) -> None:
        if self._sock is not None:
            try:
                self._sock.close()
            except OSError:
                pass
            self._sock = None


class LocalIut(Iut):
    """An IUT object in this process (``handle(request) -> response``), through
    the same NDJSON encoding: for self-tests and for running many cases fast."""

    def __init__(self, factory: Any, request_timeout: float = DEFAULT_REQUEST_TIMEOUT) -> None:
        super().__init__(request_timeout)
        self.factory = factory
        self.description = f"in-process {getattr(factory, '__name__', factory)!s}"
        self._iut: Any = None
        self._pending: list[bytes] = []

    def _open(self) -> None:
        self._iut = self.factory()
        self._pending = []

    def _send(self, data: bytes) -> None:
        if self._iut is None:
            raise IutCrashed("IUT is not running")
        self._pending.append(encode_line(self._iut.handle(decode_line(data))))

    def _recv(self, timeout: float) -> bytes:
        if not self._pending:
            raise IutTimeout("no response")
        return self._pending.pop(0)

    def close(self) -> None:
        self._iut = None


def python_module_command(module: str, *args: str) -> list[str]:
    """``[sys.executable, -m, module, *args]`` (for tests and examples)."""
    return [sys.executable, "-m", module, *args]
