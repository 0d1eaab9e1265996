"""How the two long-running processes of a SITL (``uautopilot sim``, ``uautopilot run``) take a
stop signal (here, where both may import it: the simulator must not import the command line).

The first SIGTERM or SIGINT stops the process's loop (``Stopped`` or ``KeyboardInterrupt``
raised where it runs); any later one is ignored, so that the cleanup (``--record``,
``--tlog``, the last line) runs to its end without a traceback: a terminal's Ctrl-C and the
SIGTERM of ``uautopilot sitl`` come within milliseconds of each other.

``ignore_from_now()`` (before ``main`` returns): a later stop changes nothing, up to the
process's very end. Two parts:
- now, our handlers become no-ops (a caller's own Python handler, e.g. pytest's SIGINT, comes
  back). Not SIG_IGN: that disposition is inherited by every child process started later, so
  a test calling ``main`` in-process left its worker's later children deaf to SIGTERM;
- at the process's exit (``atexit``, which runs before the interpreter's teardown), SIG_IGN
  for the signals still ours: the teardown resets every *Python* handler to SIG_DFL, and a
  SIGTERM arriving then killed the process with -15 after it had printed its stop line (seen
  in fresh-clone CI runs).
"""

from __future__ import annotations

import atexit
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


class Stopped(Exception):
    """SIGTERM: the process was asked to stop (by ``uautopilot sitl`` at the end of a flight)."""


def _stop_once(signum, frame) -> None:
    for sig in STOP_SIGNALS:  # a handler, not SIG_IGN: one already pending would be
        signal.signal(sig, _ignore)  # reported "ignored due to race condition"
    raise KeyboardInterrupt if signum == signal.SIGINT else Stopped


def _ignore(signum, frame) -> None:
    pass


_OURS = (_stop_once, _ignore)
#: the handlers found when ``stop_on_first_signal`` took over, to give back
_previous: dict[int, object] = {}
_exit_hook_registered = False


def stop_on_first_signal() -> None:
    """Install the stop-once handlers (main thread only; a signal already ignored, as
    ``uautopilot sitl`` starts its children ignoring SIGINT, stays ignored)."""
    global _exit_hook_registered
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in STOP_SIGNALS:
        current = signal.getsignal(sig)
        if current is not signal.SIG_IGN:
            if current not in _OURS:
                _previous[sig] = current
            signal.signal(sig, _stop_once)
    if not _exit_hook_registered:
        atexit.register(_ignore_at_exit)
        _exit_hook_registered = True


def ignore_from_now() -> None:
    """From here to the process's end a stop signal changes nothing (see the module's
    docstring). A stop pending at this moment is taken first (``signal.signal`` runs pending
    handlers) and dropped: the work it would have stopped is done."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in STOP_SIGNALS:
        if signal.getsignal(sig) not in _OURS:
            continue
        previous = _previous.pop(sig, None)
        caller_own = callable(previous) and previous is not signal.default_int_handler
        handler = previous if caller_own else _ignore  # Python's own SIGINT handler would
        # raise KeyboardInterrupt in the cleanup: not given back
        try:
            signal.signal(sig, handler)
        except (Stopped, KeyboardInterrupt):  # the pending stop, taken now: the handlers
            signal.signal(sig, handler)  # are _ignore by now, so this one succeeds


def _ignore_at_exit() -> None:
    for sig in STOP_SIGNALS:
        if signal.getsignal(sig) in _OURS:
            signal.signal(sig, signal.SIG_IGN)


@contextmanager
def stop_handling() -> Iterator[None]:
    """The whole rule around a process's ``main``: ``stop_on_first_signal`` on the way in,
    ``ignore_from_now`` on the way out (however it ends)."""
    stop_on_first_signal()
    try:
        yield
    finally:
        ignore_from_now()  # before the interpreter's teardown resets the handlers to SIG_DFL
