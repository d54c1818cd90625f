"""Children that die with their parent, and SIGTERM taken like Ctrl-C: no orphans.

A child of a command (a node process, a pool worker, a forked writer) calls `die_with_parent`
first thing: on Linux the kernel then sends it SIGTERM when its parent ends, however the parent
ends (SIGKILL, a crash, an OOM kill); every node takes SIGTERM as a normal stop (the recorder
finishes its bag). `die_with_parent` also checks that the parent is still the one that started
it: a parent killed before the call leaves the child re-parented, and it stops at once.

Node processes learn their parent's pid from `PARENT_ENV` (set by `nodes.launch.ChildNode`),
so a node started by hand (``ros2 run``) is left alone. `sigterm_as_interrupt` makes SIGTERM
raise KeyboardInterrupt in a command's main thread, so a command stops its children on SIGTERM
exactly as on Ctrl-C.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from typing import Iterator, Optional

__all__ = ['PARENT_ENV', 'die_with_parent', 'die_with_launcher', 'sigterm_as_interrupt',
           'child_env']

#: environment variable: the pid of the launcher a node process must not outlive
PARENT_ENV = 'DRILL_TWIN_PARENT_PID'
_PR_SET_PDEATHSIG = 1   # linux/prctl.h

_prctl = None


def _libc_prctl():
    global _prctl
    if _prctl is None and sys.platform.startswith('linux'):
        import ctypes
        import ctypes.util
        try:
            _prctl = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6',
                                 use_errno=True).prctl
        except (OSError, AttributeError):
            _prctl = False
    return _prctl or None


def die_with_parent(parent: Optional[int] = None, sig: int = signal.SIGTERM) -> bool:
    """Ask the kernel for `sig` when this process's parent ends; True if that is armed.

    `parent` [pid]: the parent expected; if this process has already been re-parented (the
    parent ended before the call), `sig` is sent to this process now. Linux only (False
    elsewhere, and nothing is sent).
    """
    prctl = _libc_prctl()
    if prctl is None:
        return False
    armed = prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    if parent is not None and os.getppid() != parent:
        os.kill(os.getpid(), sig)
    return armed


def die_with_launcher(sig: int = signal.SIGTERM) -> bool:
    """`die_with_parent` for a node process started by `ChildNode` (`PARENT_ENV` set).

    Does nothing (False) without `PARENT_ENV`; removes it from the environment, so a process
    this one starts does not inherit it.
    """
    text = os.environ.pop(PARENT_ENV, '')
    if not text.isdigit():
        return False
    return die_with_parent(int(text), sig)


def child_env(env: dict[str, str]) -> dict[str, str]:
    """Return `env` with `PARENT_ENV` set to this process's pid (for `die_with_launcher`)."""
    return dict(env, **{PARENT_ENV: str(os.getpid())})


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises KeyboardInterrupt in the main thread (as Ctrl-C does).

    Outside the main thread (where no handler can be installed) it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
