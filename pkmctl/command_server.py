"""A warm command server: `pkmctl` commands run as forks of one process that has imported the CLI
and loaded numba's machine code once, instead of each paying that start (1-2 s of CPU) again.

Start it with `python -m pkmctl.command_server SOCKET` (it listens on the Unix socket SOCKET once
warm, and ends with its parent or on SIGTERM) and set PKMCTL_SERVER=SOCKET in the environment of
the `pkmctl` commands that should use it; or run a whole make with one around it: `pkmctl serve --
make campaign` (what `make campaign` does). A command then sends its arguments, working directory,
environment, umask and standard streams (the file descriptors themselves) to the server, which
forks a worker that runs the command exactly as the console script would; the command's exit
status is the worker's, and SIGINT and SIGTERM sent to the command are passed on to the worker.
While the server warms up (SOCKET.starting, locked), a command waits for it.

The console script runs the command itself (as without a server) when no server answers, for
`pkmctl sweep` (whose local cluster forks its own workers) and `pkmctl serve`, and when the
command's environment differs from the server's in a variable read at import time (numba's, the
BLAS libraries', numpy's, Python's: IMPORT_TIME_PREFIXES), since the server's imports saw its own.
docs/architecture.md (The command server) says what a served command does not take from its client.

This module imports only the standard library: the console script imports it before anything else.
"""
from __future__ import annotations

import json
import os
import select
import signal
import socket
import sys

IMPORT_TIME_PREFIXES = ("NUMBA_", "OPENBLAS_", "GOTO", "OMP_", "MKL_", "NPY_", "PYTHON", "MPL", "HDF5_", "KMP_")
_MAX_MESSAGE = 1 << 20  # bytes: arguments and environment of one command
LAZY_IMPORTS = ("scipy.signal", "scipy.optimize", "scipy.interpolate", "scipy.stats", "pandas")
WARM_UP_WAIT = 180.0  # s a command waits for a server still warming up (compiling, on a cold cache)
ANSWER_TIMEOUT = 60.0  # s a command waits for a listening server to start it


def _import_time_environment(env: dict[str, str]) -> dict[str, str]:
    return {k: v for k, v in env.items() if k.startswith(IMPORT_TIME_PREFIXES)}


# --- the client: the console script ---------------------------------------------------------------


def forward(argv: list[str]) -> int | None:
    """Run `pkmctl ARGV` in the server named by PKMCTL_SERVER and return its exit status, or None
    when this command is to run here (no server named or answering, a sweep, a `serve`, another
    environment)."""
    path = os.environ.get("PKMCTL_SERVER")
    if not path or argv[:1] in (["sweep"], ["serve"]):
        return None
    conn = _connect(path)
    if conn is None:
        return None
    replies = conn.makefile("rb")  # one buffer: the pid and the status may arrive in one read
    worker: list[int] = []
    pending: list[int] = []

    def pass_on(signum: int, _frame: object) -> None:
        if not worker:
            pending.append(signum)  # the worker starts once the server answers
            return
        try:
            os.kill(worker[0], signum)
        except ProcessLookupError:
            pass

    ignored = [sig for sig in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(sig) is signal.SIG_IGN]
    previous = {sig: signal.signal(sig, pass_on) for sig in (signal.SIGINT, signal.SIGTERM) if sig not in ignored}
    umask = os.umask(0)
    os.umask(umask)
    try:
        request = json.dumps({"argv": [sys.argv[0], *argv], "cwd": os.getcwd(), "env": dict(os.environ),
                              "ignored": [int(sig) for sig in ignored], "umask": umask,
                              "streams": [[s.encoding, s.errors] for s in (sys.stdin, sys.stdout, sys.stderr)]})
        socket.send_fds(conn, [request.encode() + b"\n"], [0, 1, 2])
        conn.settimeout(ANSWER_TIMEOUT)
        reply = _read_line(replies)
        conn.settimeout(None)
    except (OSError, ValueError, AttributeError):  # no such directory, closed streams, no answer: run here
        reply = {"refused": True}
    if reply.get("refused"):
        conn.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for signum in pending:  # before anything started: as if this process had received it
            os.kill(os.getpid(), signum)
        return None
    worker.append(reply["pid"])
    for signum in pending:
        pass_on(signum, None)
    try:
        status = _read_line(replies)
    except (OSError, ValueError):
        sys.stderr.write("pkmctl: the command server ended before the command did\n")
        return 1
    if "signal" in status:  # the worker ended by a signal it did not handle: so does this process
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_DFL)
        os.kill(os.getpid(), status["signal"])
        return 128 + status["signal"]
    return int(status["exit"])


def _connect(path: str) -> socket.socket | None:
    """A connection to the server at `path`; while it is still warming up (`path`.starting exists
    and it holds the marker's lock), wait for it, at most WARM_UP_WAIT s; None if there is none."""
    import fcntl
    import time

    deadline = time.monotonic() + WARM_UP_WAIT
    while (conn := _try_connect(path)) is None:
        try:
            with open(f"{path}.starting", "rb") as marker:
                fcntl.flock(marker, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:  # its server holds it: still warming up
            if time.monotonic() > deadline:
                return None
            time.sleep(0.05)
            continue
        except OSError:  # no marker
            pass
        return _try_connect(path)  # the server has died, or has just started listening
    return conn


def _try_connect(path: str) -> socket.socket | None:
    conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        conn.connect(path)
        return conn
    except OSError:
        conn.close()
        return None


def _read_line(replies) -> dict:
    line = replies.readline()
    if not line.endswith(b"\n"):
        raise ValueError("connection closed")
    return json.loads(line)


# --- the server -----------------------------------------------------------------------------------


def serve(path: str) -> None:
    """Warm up, listen on `path` and fork a handler per command until SIGTERM or the parent's end.
    While it warms up, `path`.starting names its pid: a command waits for it rather than compiling
    the same kernels beside it."""
    import fcntl

    parent = os.getppid()
    starting = f"{path}.starting"
    marker = open(f"{starting}.tmp", "w", encoding="utf-8")  # held, locked, until the server listens
    fcntl.flock(marker, fcntl.LOCK_EX)
    marker.write(str(os.getpid()))
    marker.flush()
    os.replace(f"{starting}.tmp", starting)
    try:
        os.setsid()  # a terminal's Ctrl-C reaches each command once, through its client, not the server
    except OSError:  # already a process group's leader
        pass
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    try:
        import pkmctl.cli  # noqa: F401

        _warm_up()
        env = _import_time_environment(dict(os.environ))
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        staging = f"{path}.{os.getpid()}.tmp"
        listener.bind(staging)
        listener.listen(64)
        os.replace(staging, path)  # clients see the socket only once it accepts
    except Exception as error:  # the commands run on their own, as without a server
        sys.stderr.write(f"pkmctl: the command server did not start ({type(error).__name__}: {error}); "
                         "each command runs on its own\n")
        return
    finally:
        os.unlink(starting)
        marker.close()
    try:
        while os.getppid() == parent:
            if not select.select([listener], [], [], 1.0)[0]:
                _reap()
                continue
            conn, _ = listener.accept()
            if os.fork() == 0:
                status = 1
                try:
                    listener.close()
                    signal.signal(signal.SIGTERM, signal.SIG_DFL)
                    status = _handle(conn, env)
                finally:  # whatever happens in a handler, it never returns into the server's loop
                    os._exit(status)
            conn.close()
            _reap()
    finally:
        listener.close()
        try:
            os.unlink(path)
        except FileNotFoundError:
            pass


def _warm_up() -> None:
    """Import every command module and have numba's machine code of the kernels the commands use in
    this process: the closed loop under PD here while a forked child compiles (or loads) the others
    on another core, then those from the cache just filled. One server at a time (a lock beside the
    system's temporary files), so that two servers do not compile the same kernel twice."""
    import fcntl
    import tempfile

    from pkmctl.sweep.execute import warm_up

    for module in ("report", "ilc_design", "ilc_step", "response_excitation", "response_build", "response_import",
                   "import_measurements", "identify_actuators", "blocked_piston_test",
                   "evaluate_actuator_feedforward", "init"):
        __import__(f"pkmctl.commands.{module}")
    for module in LAZY_IMPORTS:  # what the stages import where they need it (a second each, for a fresh process)
        __import__(module)
    with open(os.path.join(tempfile.gettempdir(), f"pkmctl-compile-{os.getuid()}.lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        child = os.fork() if len(os.sched_getaffinity(0)) > 1 else None
        if child == 0:
            try:
                _compile_the_others()
            finally:
                os._exit(0)
        warm_up()
        if child:
            os.waitpid(child, 0)
        _compile_the_others()


def _compile_the_others() -> None:
    """The identification's kernels (a one-harmonic excitation design) and the closed loop under
    computed-force feedback. (Not the hydraulic machine's: a PaLiDA campaign would wait for it.)"""
    import pkmctl
    from pkmctl.config import ExcitationSpec, FeedbackConfig

    machine = pkmctl.build_machine(pkmctl.load_preset("palida"))
    pkmctl.design_trajectory(machine, ExcitationSpec(harmonics=1, periods=1, starts=1, refine=1, max_iterations=1,
                                                     grid_points=20))
    small = pkmctl.design_trajectory(machine, pkmctl.CircleSpec(centre=[0, 0, 0.65], radius=0.005,
                                                               path_speed=0.05, ramp_time=0.05)).trajectory
    pkmctl.simulate(machine, small, pkmctl.RunSettings(seed=0, feedback=FeedbackConfig(law="computed_force")))


def _reap() -> None:
    try:
        while os.waitpid(-1, os.WNOHANG)[0]:
            pass
    except ChildProcessError:
        pass


def _handle(conn: socket.socket, env: dict[str, str]) -> int:
    """The handler of one command (a fork of the server): fork the worker, pass on its status; stop
    it (SIGTERM) if the client goes away first."""
    message, fds, _flags, _addr = socket.recv_fds(conn, _MAX_MESSAGE, 3)
    while not message.endswith(b"\n"):
        chunk = conn.recv(_MAX_MESSAGE)
        if not chunk:
            return 0
        message += chunk
    request = json.loads(message)
    if len(fds) != 3 or _import_time_environment(request["env"]) != env:
        for fd in fds:
            os.close(fd)
        conn.sendall(b'{"refused": true}\n')
        return 0
    # SIGINT and SIGTERM held back until the worker has the console script's handlers
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    worker = os.fork()
    if worker == 0:
        status = 1
        try:
            conn.close()
            status = _run(request, fds)
        finally:
            os._exit(status)
    for fd in fds:
        os.close(fd)
    try:
        conn.sendall(json.dumps({"pid": worker}).encode() + b"\n")
    except OSError:  # the client is gone before its command started
        os.kill(worker, signal.SIGKILL)
        os.waitpid(worker, 0)
        return 0
    _wait_for(worker, conn)
    _, status = os.waitpid(worker, 0)
    reply = ({"signal": os.WTERMSIG(status)} if os.WIFSIGNALED(status) else {"exit": os.WEXITSTATUS(status)})
    try:
        conn.sendall(json.dumps(reply).encode() + b"\n")
    except OSError:
        pass
    return 0


def _wait_for(worker: int, conn: socket.socket) -> None:
    """Wait until the worker ends; if the client hangs up first, stop its command as SIGTERM does."""
    try:
        ended = os.pidfd_open(worker)
    except (AttributeError, OSError):  # no pidfd (a kernel before 5.3, a sandbox): poll
        ended = None
    watched = [conn] + ([ended] if ended is not None else [])
    try:
        while True:
            ready = select.select(watched, [], [], None if ended is not None else 0.05)[0]
            if ended in ready or (ended is None and os.waitid(os.P_PID, worker, os.WEXITED | os.WNOHANG | os.WNOWAIT)):
                return
            if conn in ready:
                try:
                    gone = not conn.recv(1)
                except OSError:
                    gone = True
                if gone:
                    os.kill(worker, signal.SIGTERM)
                    watched.remove(conn)
    finally:
        if ended is not None:
            os.close(ended)


def _run(request: dict, fds: list[int]) -> int:
    """The worker: the client's streams, directory, environment and arguments, then the console
    script's main; returns its exit status."""
    from pkmctl.cli import restart_clock
    from pkmctl.entry import run_here

    for target, fd in enumerate(fds):
        if fd != target:
            os.dup2(fd, target)
            os.close(fd)
    (in_encoding, in_errors), (out_encoding, out_errors), (err_encoding, err_errors) = request["streams"]
    sys.stdin = open(0, "r", encoding=in_encoding, errors=in_errors, closefd=False)
    sys.stdout = open(1, "w", encoding=out_encoding, errors=out_errors, closefd=False,
                      buffering=-1 if not os.isatty(1) else 1)
    sys.stderr = open(2, "w", encoding=err_encoding, errors=err_errors, closefd=False, buffering=1)
    os.umask(request["umask"])
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    sys.argv = request["argv"]
    restart_clock()
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGCHLD):
        signal.signal(sig, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    for sig in request["ignored"]:  # as the client had them (a command started with nohup, say)
        signal.signal(sig, signal.SIG_IGN)

    def handlers_installed() -> None:  # a signal held back since the fork arrives now, inside the command
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})

    try:
        run_here(handlers_installed)
        code = 0
    except SystemExit as done:
        code = done.code if isinstance(done.code, int) else (0 if done.code is None else 1)
        if not isinstance(done.code, (int, type(None))):
            sys.stderr.write(f"{done.code}\n")
    except KeyboardInterrupt:
        code = 130
    except BaseException:  # as the interpreter would: the traceback, exit 1
        import traceback

        traceback.print_exc()
        code = 1
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except OSError:
            pass
    return code


def around(command: list[str]) -> int:
    """Run `command` with a server of its own named in its environment; returns its exit status.
    A command started while the server warms up (a few seconds; on a cold numba cache, its compile)
    waits for it."""
    import shutil
    import subprocess
    import tempfile
    import time

    folder = tempfile.mkdtemp(prefix="pkmctl-server-")
    path = os.path.join(folder, "socket")
    server = subprocess.Popen([sys.executable, "-P", "-m", "pkmctl.command_server", path], stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL)  # -P: no module of the current folder shadows one
    try:
        while not (os.path.exists(f"{path}.starting") or os.path.exists(path)) and server.poll() is None:
            time.sleep(0.01)  # its first act (some 50 ms): from then on, the commands wait for it
        # close_fds=False: a make keeps the jobserver its parent make handed it
        child = subprocess.Popen(command, env={**os.environ, "PKMCTL_SERVER": path}, close_fds=False)
        signal.signal(signal.SIGTERM, lambda signum, _frame: child.send_signal(signum))
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a terminal's Ctrl-C reaches the command's group itself
        return child.wait()
    finally:
        server.terminate()
        server.wait()
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    serve(sys.argv[1])
