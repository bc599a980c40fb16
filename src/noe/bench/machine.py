"""Where a benchmark runs: the machine's name and load, and redirection of output that is not ours."""

from __future__ import annotations

import contextlib
import os
import platform
import sys


def machine_name() -> str:
    """CPU model, core count and Python, as far as the OS tells."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.python_implementation()} {platform.python_version()}"


def load_average() -> float | None:
    """1-minute load average (None where the OS does not say)."""
    try:
        return float(os.getloadavg()[0])
    except (OSError, AttributeError):
        return None


def _redirect_fd(fd: int, target_fd: int):
    """Point file descriptor ``fd`` at ``target_fd``; returns a copy of the old one (None if impossible)."""
    try:
        saved = os.dup(fd)
    except OSError:
        return None
    os.dup2(target_fd, fd)
    return saved


def _flush_c_stdio() -> None:
    """Flush the C library's stdout/stderr buffers (what compiled solvers printed), so that it
    lands where the descriptors point now, not after they are restored."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None).fflush(None)


def _std_fileno(stream) -> int | None:
    try:
        return stream.fileno()
    except (AttributeError, OSError, ValueError):
        return None


@contextlib.contextmanager
def stdout_to_stderr():
    """Send everything written to stdout meanwhile (Python and C level) to stderr,
    so that ``noe bench --json`` prints exactly one object on stdout."""
    sys.stdout.flush()
    _flush_c_stdio()
    out, err = _std_fileno(sys.__stdout__), _std_fileno(sys.__stderr__)
    saved = _redirect_fd(out, err) if out is not None and err is not None else None
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        if saved is not None:
            sys.__stdout__.flush()
            _flush_c_stdio()
            os.dup2(saved, out)
            os.close(saved)


@contextlib.contextmanager
def solver_output_discarded():
    """Discard what is printed meanwhile, through Python's ``sys.stdout`` / ``sys.stderr`` and by
    compiled code on file descriptors 1 and 2.

    For the QP solver table only (``noe.bench.flight.replay``), where nothing of ours prints:
    OSQP 1.x prints "Polishing not needed ..." (through ``sys.stdout``) on every solve with an
    empty active set whatever its ``verbose`` setting, and PIQP warns on the C stderr at every
    setup with a constraint row unbounded on both sides; neither has an option to stay quiet."""
    fds = [fd for fd in (_std_fileno(sys.__stdout__), _std_fileno(sys.__stderr__)) if fd is not None]
    for stream in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
        with contextlib.suppress(AttributeError, OSError, ValueError):
            stream.flush()
    _flush_c_stdio()
    devnull = os.open(os.devnull, os.O_WRONLY)
    saved = [(fd, _redirect_fd(fd, devnull)) for fd in fds]
    try:
        with open(os.devnull, "w") as sink, contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            yield
    finally:
        _flush_c_stdio()
        for fd, copy in saved:
            if copy is not None:
                os.dup2(copy, fd)
                os.close(copy)
        os.close(devnull)
