"""Run the processes of a launch plan: start, prefix output, respawn with back-off, stop cleanly.

Each process runs in its own session (so its own process group): a Ctrl-C in the terminal
reaches only the launcher, which then stops the children in order -- SIGINT, wait,
SIGTERM, wait, SIGKILL to each process group -- and reaps every one of them. The graph
daemon, if the launcher started it, is started first and stopped last. Generated
parameter files live in one temporary folder removed at shutdown.

The graph daemon is watched like a respawning node, whoever started it: the launcher's own
daemon by its exit, one found already running (another launch's, a hand-started one) by a
ping every second. When it is gone a new one is started with the same back-off and
give-up as a node (the launch stops if it keeps dying: no node works without it); the
nodes notice at their next heartbeat and register again with the new daemon. If another
process brings one up first, that one is watched instead.

Policy, as ``ros2 launch``: a process that exits is reported and the rest keep running,
unless it is ``required`` (then everything stops) or ``respawn`` (then it is restarted
after ``respawn_delay`` doubled at every death in a row, and given up after
``max_deaths`` deaths within ``death_window`` seconds). A node exiting with
:data:`~sparsemocap.graph.launch.CONFIG_ERROR_EXIT` (78, a bad parameter) is never
respawned. When nothing is left running or waiting to respawn, the launch ends.

A ``container`` action is one process like any other: respawning it brings back all of
its nodes (they register again under their own names); its parameter file holds every
composed node's parameters, keyed by each one's fully qualified name.
"""

from __future__ import annotations

import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Sequence

import yaml

from sparsemocap.graph.launch import CONFIG_ERROR_EXIT, ProcessAction

__all__ = ["Supervisor", "describe_exit", "backoff_delay"]

_MAX_BACKOFF = 30.0  # s; the longest wait between respawns
_DAEMON_RESPAWN_DELAY = 0.5  # s; the first wait before replacing a graph daemon, doubled at every death in a row
_DAEMON_START_TIMEOUT = 10.0  # s; a new daemon that does not answer by then is counted as a death
_DAEMON_PING_S = 1.0  # s between pings of a daemon another process started
_DAEMON_MISSES = 3  # unanswered pings in a row before it counts as gone (a busy daemon may miss one)

# argv: LAUNCHER_PID PROGRAM ARGS...; PR_SET_PDEATHSIG = 1, kept across execve
_DEATHSIG_SHIM = (
    "import ctypes, os, signal, sys\n"
    "ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM, 0, 0, 0)\n"
    "if os.getppid() != int(sys.argv[1]): os._exit(1)  # the launcher died before prctl\n"
    "os.execv(sys.argv[2], sys.argv[2:])\n"
)


def describe_exit(code: int) -> str:
    """``'exit code 3'`` or ``'killed by SIGKILL'`` for a Popen return code."""
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def backoff_delay(base: float, deaths_in_row: int, cap: float = _MAX_BACKOFF) -> float:
    """Seconds to wait before respawn number ``deaths_in_row`` (1, 2, ...): ``base * 2**(n-1)``, capped.

    With ``base == 0`` the first respawn is immediate and later ones back off from 0.1 s,
    so a crash loop never spins.
    """
    if base <= 0:
        return 0.0 if deaths_in_row <= 1 else min(cap, 0.1 * 2.0 ** (deaths_in_row - 2))
    return min(cap, base * 2.0 ** (deaths_in_row - 1))


@dataclass
class _Child:
    action: ProcessAction
    params_file: Path | None = None
    popen: subprocess.Popen | None = None
    state: str = "pending"  # pending | starting (the daemon only) | running | waiting (to respawn) | down
    deaths: deque = field(default_factory=deque)  # death times (monotonic s)
    in_row: int = 0
    next_start: float = 0.0
    started_at: float = 0.0
    last_stderr: str = ""
    threads: list[threading.Thread] = field(default_factory=list)
    log: IO | None = None


class Supervisor:
    """Start and watch a list of processes until shutdown.

    Parameters
    ----------
    processes : list of ProcessAction
        In start order.
    out : text stream, default=sys.stdout
        Where prefixed output lines and the launcher's own ``[launch]`` reports go.
    start_daemon : bool, default=True
        Start the graph daemon first if none is running (and stop it last); watch the
        daemon, this one or one found running, and start a new one when it is gone.
    max_deaths : int, default=5
        A respawning process that dies this many times within ``death_window`` is left down.
    death_window : float, default=60.0
        Seconds.
    sigint_timeout, sigterm_timeout : float, default=5.0
        Seconds to wait after SIGINT, then after SIGTERM, before the next signal.
    log_dir : path, optional
        Folder for the log files of ``output: log`` processes (one ``LABEL.log`` each);
        default ``$SPARSEMOCAP_LOG_DIR/launch-DATE-TIME-PID``, ``$SPARSEMOCAP_LOG_DIR``
        defaulting to ``~/.sparsemocap/log``. Created only if used.
    """

    def __init__(self, processes: Sequence[ProcessAction], *, out: IO | None = None, start_daemon: bool = True,
                 max_deaths: int = 5, death_window: float = 60.0, sigint_timeout: float = 5.0,
                 sigterm_timeout: float = 5.0, log_dir: str | os.PathLike | None = None):
        self.processes = list(processes)
        self.out = out
        self.start_daemon = start_daemon
        self.max_deaths = max_deaths
        self.death_window = death_window
        self.sigint_timeout = sigint_timeout
        self.sigterm_timeout = sigterm_timeout
        self.log_dir = log_dir
        self._stop = threading.Event()
        self._reason = ""
        self._lock = threading.Lock()
        self._children: list[_Child] = []
        self._daemon: _Child | None = None  # the daemon watched: started here (popen) or found running (no popen)
        self._daemon_misses = 0
        self._daemon_next_ping = 0.0
        self._tmp: Path | None = None
        self._log_folder: Path | None = None
        self.exit_code = 0

    # ----------------------------------------------------------------- reporting
    def _write(self, line: str) -> None:
        stream = self.out or sys.stdout
        with self._lock:
            try:
                stream.write(line + "\n")
                stream.flush()
            except (OSError, ValueError):
                pass  # a closed terminal or pipe must not stop the draining (a full pipe blocks the child)

    def report(self, message: str) -> None:
        """A line from the launcher itself, prefixed ``[launch]``."""
        self._write(f"[launch] {message}")

    # ----------------------------------------------------------------- lifecycle
    def request_shutdown(self, reason: str = "shutdown requested") -> None:
        """Ask :meth:`run` to stop everything (safe from signal handlers and other threads)."""
        if not self._stop.is_set():
            self._reason = reason
            self._stop.set()

    def run(self, install_signal_handlers: bool = True) -> int:
        """Start everything, supervise until shutdown, stop everything; return the exit code.

        0 after a clean shutdown; 1 if a required process failed (or keeps dying);
        78 if a node stopped with a configuration error.
        """
        previous = {}
        if install_signal_handlers:
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                previous[sig] = signal.signal(sig, self._on_signal)
        self._tmp = Path(tempfile.mkdtemp(prefix="sparsemocap-launch-"))
        try:
            self._start_daemon()
            self._children = [_Child(a) for a in self.processes]
            for child in self._children:
                if self._stop.is_set():
                    break
                self._write_params(child)
                self._start(child)
            self._supervise()
        finally:
            self._shutdown()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        return self.exit_code

    def _on_signal(self, signum: int, frame) -> None:
        if self._stop.is_set():  # second Ctrl-C: don't wait politely any more
            self.sigint_timeout = self.sigterm_timeout = 0.5
            return
        self.request_shutdown(f"received {signal.Signals(signum).name}")

    def _supervise(self) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            for child in self._children:
                if child.state == "running" and child.popen.poll() is not None:
                    self._on_exit(child, child.popen.returncode)
                elif child.state == "waiting" and now >= child.next_start:
                    self._start(child)
            if self._daemon is not None:
                self._watch_daemon(now)
            if self._children and all(c.state == "down" for c in self._children):
                self.request_shutdown("all processes have exited")
            elif not self._children:
                self.request_shutdown("nothing to launch")
            self._stop.wait(0.05)

    # ----------------------------------------------------------------- start / exit
    def _write_params(self, child: _Child) -> None:
        a = child.action
        if a.kind == "executable":
            return
        path = self._tmp / f"{a.label.replace('/', '__')}.params.yaml"
        path.write_text(yaml.safe_dump(a.params_document(), sort_keys=False))
        child.params_file = path

    def _spawn(self, child: _Child, argv: list[str]) -> None:
        a = child.action
        env = dict(os.environ)  # SPARSEMOCAP_GRAPH and everything else passed through untouched
        env.update(a.env)
        env.setdefault("PYTHONUNBUFFERED", "1")  # so prefixed lines arrive as they are printed
        program = shutil.which(argv[0])
        if program is None:
            raise FileNotFoundError(f"no executable {argv[0]!r}")
        if sys.platform.startswith("linux"):
            # exec through a shim that asks the kernel to SIGTERM the child if the launcher
            # itself dies (even by SIGKILL), so a killed launcher leaves no orphans; same pid
            argv = [sys.executable, "-S", "-c", _DEATHSIG_SHIM, str(os.getpid()), program, *argv[1:]]
        child.popen = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, env=env, start_new_session=True)
        child.started_at = time.monotonic()
        child.state = "running"
        if a.output == "log" and child.log is None:
            if self._log_folder is None:  # one folder per launcher run
                root = Path(os.environ.get("SPARSEMOCAP_LOG_DIR") or Path.home() / ".sparsemocap" / "log")
                self._log_folder = Path(self.log_dir) if self.log_dir else \
                    root / f"launch-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
            folder = self._log_folder
            folder.mkdir(parents=True, exist_ok=True)
            child.log = open(folder / f"{a.label.replace('/', '__')}.log", "a")
            self.report(f"{a.label!r} logs to {child.log.name}")

    def _pump_output(self, child: _Child) -> None:
        """Start the threads copying the child's stdout and stderr, line by line, prefixed."""
        child.threads = [
            threading.Thread(target=self._pump, args=(child, child.popen.stdout, False), daemon=True),
            threading.Thread(target=self._pump, args=(child, child.popen.stderr, True), daemon=True),
        ]
        for t in child.threads:
            t.start()

    def _start(self, child: _Child) -> None:
        argv = child.action.command(child.params_file)
        try:
            self._spawn(child, argv)
        except OSError as exc:
            child.state = "down"
            self.report(f"cannot start {child.action.label!r} ({shlex.join(argv)}): {exc}")
            if child.action.required:
                self.exit_code = 1
                self.request_shutdown(f"required process {child.action.label!r} could not start")
            return
        self.report(f"started {child.action.label!r} (pid {child.popen.pid})")
        self._pump_output(child)

    def _pump(self, child: _Child, pipe: IO[bytes], is_stderr: bool) -> None:
        label = child.action.label
        for raw in iter(pipe.readline, b""):
            line = raw.decode("utf-8", "replace").rstrip("\r\n")
            if is_stderr and line.strip():
                child.last_stderr = line.strip()
            if child.log is not None:
                with self._lock:
                    child.log.write(line + "\n")
                    child.log.flush()
                if not is_stderr:
                    continue
            self._write(f"[{label}] {line}")
        pipe.close()

    def _collect(self, child: _Child) -> None:
        """Let the output threads drain what the dead process wrote."""
        for t in child.threads:
            t.join(timeout=1.0)

    def _on_exit(self, child: _Child, code: int) -> None:
        self._collect(child)
        a = child.action
        now = time.monotonic()
        last = f", last stderr line: {child.last_stderr!r}" if child.last_stderr else ""
        if code == CONFIG_ERROR_EXIT and a.kind != "executable":
            child.state = "down"
            self.exit_code = self.exit_code or CONFIG_ERROR_EXIT
            self.report(f"node {a.label!r} stopped with a configuration error (exit code {code}){last}; not respawning")
            if a.required:
                self.exit_code = 1
                self.request_shutdown(f"required node {a.label!r} has a configuration error")
            return
        if a.respawn:
            child.deaths.append(now)
            while child.deaths and now - child.deaths[0] > self.death_window:
                child.deaths.popleft()
            # a run that lasted longer than the window resets the back-off
            child.in_row = 1 if now - child.started_at > self.death_window else child.in_row + 1
            if len(child.deaths) >= self.max_deaths:
                child.state = "down"
                self.report(f"node {a.label!r} keeps dying: {describe_exit(code)}{last}; "
                            f"{len(child.deaths)} deaths within {self.death_window:g} s, leaving it down")
                if a.required:
                    self.exit_code = 1
                    self.request_shutdown(f"required process {a.label!r} keeps dying")
                return
            delay = backoff_delay(a.respawn_delay, child.in_row)
            child.state = "waiting"
            child.next_start = now + delay
            self.report(f"{a.label!r} died ({describe_exit(code)}){last}; respawning in {delay:.2g} s")
            return
        child.state = "down"
        self.report(f"{a.label!r} exited ({describe_exit(code)}){last if code else ''}")
        if a.required:
            if code != 0:
                self.exit_code = 1
            self.request_shutdown(f"required process {a.label!r} exited")

    # ----------------------------------------------------------------- daemon
    def _start_daemon(self) -> None:
        """Start the graph daemon unless one answers already, wait until it does; watch it either way."""
        if not self.start_daemon:
            return
        try:
            from sparsemocap.graph.daemon import is_running
        except ImportError:
            return  # the runtime's daemon does not exist yet: nodes find each other without it
        self._daemon = _Child(ProcessAction(kind="executable", label="daemon", program=[]))
        if is_running():
            self._adopt_daemon(time.monotonic())
            return
        if not self._spawn_daemon():
            self._daemon.state = "down"  # not watched: a daemon that cannot start at all would only loop
            return
        daemon = self._daemon
        deadline = time.monotonic() + _DAEMON_START_TIMEOUT
        while not is_running() and daemon.popen.poll() is None and time.monotonic() < deadline and not self._stop.is_set():
            self._stop.wait(0.05)
        if daemon.popen.poll() is None:
            daemon.state = "running"  # answering, or slow: a silent one is noticed only when it exits
        elif is_running():
            self.report("graph daemon started elsewhere meanwhile; watching that one")
            self._adopt_daemon(time.monotonic())
        else:
            self._collect(daemon)
            daemon.state = "down"  # a first start that fails (bad address, keys) would fail again: not retried
            self.report(f"graph daemon failed to start ({describe_exit(daemon.popen.returncode)}): {daemon.last_stderr}")

    def _spawn_daemon(self) -> bool:
        """Start a daemon process (state ``starting``); False, reported, if it cannot be started."""
        from sparsemocap.graph.daemon import daemon_command
        daemon = self._daemon
        argv = list(daemon_command())
        daemon.action = ProcessAction(kind="executable", label="daemon", program=argv)
        daemon.last_stderr = ""
        try:
            self._spawn(daemon, argv)
        except OSError as exc:
            self.report(f"cannot start the graph daemon ({shlex.join(argv)}): {exc}")
            return False
        daemon.state = "starting"
        self.report(f"started graph daemon (pid {daemon.popen.pid})")
        self._pump_output(daemon)
        return True

    def _adopt_daemon(self, now: float) -> None:
        """Watch a daemon another process started (by pings: it is not our child)."""
        self._daemon.popen = None
        self._daemon.state = "running"
        self._daemon.started_at = now
        self._daemon_misses = 0
        self._daemon_next_ping = now + _DAEMON_PING_S

    def _watch_daemon(self, now: float) -> None:
        """One supervision step for the daemon: notice it gone, start a new one when due."""
        daemon = self._daemon
        if daemon.state == "starting":
            self._check_daemon_start(now)
        elif daemon.state == "waiting" and now >= daemon.next_start:
            self._replace_daemon(now)
        elif daemon.state == "running":
            gone = self._daemon_gone(now)
            if gone:
                self._on_daemon_death(now, gone)

    def _check_daemon_start(self, now: float) -> None:
        """A daemon being started: running once it answers; a death if it exits or stays silent."""
        from sparsemocap.graph.daemon import is_running
        daemon = self._daemon
        if daemon.popen.poll() is not None:
            self._collect(daemon)
            if is_running():  # it lost the race to a daemon another launcher started meanwhile
                self.report("graph daemon started elsewhere meanwhile; watching that one")
                self._adopt_daemon(now)
                return
            self._on_daemon_death(now, f"failed to start ({describe_exit(daemon.popen.returncode)}): "
                                       f"{daemon.last_stderr or 'no error output'}")
        elif is_running(timeout=0.2):
            daemon.state = "running"
        elif now - daemon.started_at > _DAEMON_START_TIMEOUT:
            self._stop_group([daemon])
            self._on_daemon_death(now, f"did not answer within {_DAEMON_START_TIMEOUT:g} s of starting")

    def _daemon_gone(self, now: float) -> str | None:
        """How the watched daemon went away, or None while it is there."""
        daemon = self._daemon
        if daemon.popen is not None:
            if daemon.popen.poll() is None:
                return None
            self._collect(daemon)
            return (f"stopped unexpectedly ({describe_exit(daemon.popen.returncode)}): "
                    f"{daemon.last_stderr or 'no error output'}")
        if now < self._daemon_next_ping:
            return None
        from sparsemocap.graph.daemon import is_running
        self._daemon_misses = 0 if is_running() else self._daemon_misses + 1
        self._daemon_next_ping = time.monotonic() + _DAEMON_PING_S
        if self._daemon_misses < _DAEMON_MISSES:
            return None
        return f"(started elsewhere) stopped answering ({_DAEMON_MISSES} pings in a row)"

    def _on_daemon_death(self, now: float, how: str) -> None:
        """Count a daemon death as a respawning node's; schedule a new one, or stop the launch."""
        daemon = self._daemon
        daemon.deaths.append(now)
        while daemon.deaths and now - daemon.deaths[0] > self.death_window:
            daemon.deaths.popleft()
        daemon.in_row = 1 if now - daemon.started_at > self.death_window else daemon.in_row + 1
        if len(daemon.deaths) >= self.max_deaths:
            daemon.state = "down"
            self.report(f"graph daemon keeps dying: {how}; {len(daemon.deaths)} deaths within "
                        f"{self.death_window:g} s, leaving it down")
            self.exit_code = 1
            self.request_shutdown("the graph daemon keeps dying")
            return
        delay = backoff_delay(_DAEMON_RESPAWN_DELAY, daemon.in_row)
        daemon.state = "waiting"
        daemon.next_start = now + delay
        self.report(f"graph daemon {how}; starting a new one in {delay:.2g} s")

    def _replace_daemon(self, now: float) -> None:
        """Start the new daemon, unless one answers already (another launcher was quicker)."""
        from sparsemocap.graph.daemon import is_running
        if is_running():
            self.report("graph daemon started elsewhere meanwhile; watching that one")
            self._adopt_daemon(now)
        elif not self._spawn_daemon():
            self._on_daemon_death(now, "could not be started")

    # ----------------------------------------------------------------- shutdown
    def _stop_group(self, children: list[_Child]) -> None:
        """SIGINT, wait, SIGTERM, wait, SIGKILL to each live child's process group; reap all."""
        live = [c for c in children if c.popen is not None and c.popen.returncode is None]
        for sig, timeout in ((signal.SIGINT, self.sigint_timeout), (signal.SIGTERM, self.sigterm_timeout), (signal.SIGKILL, None)):
            live = [c for c in live if c.popen.poll() is None]
            if not live:
                break
            if sig != signal.SIGINT:
                self.report(f"sending {sig.name} to {', '.join(repr(c.action.label) for c in live)}")
            for c in live:
                try:
                    os.killpg(c.popen.pid, sig)
                except (ProcessLookupError, PermissionError):
                    pass
            deadline = time.monotonic() + (timeout if timeout is not None else 10.0)
            for c in live:
                try:
                    c.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for c in children:
            if c.popen is not None:
                c.popen.wait()  # reap
                # the group leader is gone; take down anything it left in its group
                try:
                    os.killpg(c.popen.pid, signal.SIGKILL)
                except (ProcessLookupError, PermissionError):
                    pass
                self._collect(c)
            if c.log is not None:
                c.log.close()
                c.log = None

    def _shutdown(self) -> None:
        if self._reason:
            self.report(f"shutting down: {self._reason}")
        self._stop.set()
        self._stop_group(self._children)
        for c in self._children:
            c.state = "down"
        if self._daemon is not None and self._daemon.popen is not None:
            was_running = self._daemon.popen.poll() is None
            self._stop_group([self._daemon])
            if was_running:
                self.report(f"graph daemon stopped ({describe_exit(self._daemon.popen.returncode)})")
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
