"""A command started as a terminal starts its foreground job: SIGINT at its default, unblocked.

A test process need not have that itself (what an xdist worker was given, or something that ran in
it before, is not the terminal's), and a child inherits both the disposition and the mask: a
Python started with SIGINT ignored never installs its KeyboardInterrupt handler, and a Ctrl-C
test would then test the test process. Twice the two Ctrl-C tests failed together at load 10
with Ctrl-C lost; :func:`sigint_state` goes into their failure messages.
"""

from __future__ import annotations

import signal
import sys

_RESET = (
    "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); "
    "signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT}); "
    "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])"
)


def foreground(args: list[str]) -> list[str]:
    """``[sys.executable, *args]`` run with SIGINT reset to its default first (through exec)."""
    return [sys.executable, "-c", _RESET, *args]


def sigint_state() -> str:
    """This process's SIGINT handler and whether this thread blocks it (for failure messages)."""
    blocked = signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])
    return f"test process: SIGINT handler {signal.getsignal(signal.SIGINT)!r}, blocked {blocked}"
