"""How the two long-running processes of a SITL (``uautopilot sim``, ``uautopilot run``) take a
stop signal (here, where both may import it: the simulator must not import the command line).

The first SIGTERM or SIGINT stops the process's loop (``Stopped`` or ``KeyboardInterrupt``
raised where it runs); any later one is ignored, so that the cleanup (``--record``,
``--tlog``, the last line) runs to its end without a traceback: a terminal's Ctrl-C and the
SIGTERM of ``uautopilot sitl`` come within milliseconds of each other.

``ignore_from_now()`` ends that: every later stop signal is ignored at the operating-system
level. It must be called before ``main`` returns, because the interpreter's teardown resets
every *Python* handler to SIG_DFL (it keeps SIG_IGN): a SIGTERM arriving then killed the
process with -15 after it had printed its stop line (seen in fresh-clone CI runs).
"""

from __future__ import annotations

import signal
import threading

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


class Stopped(Exception):
    """SIGTERM: the process was asked to stop (by ``uautopilot sitl`` at the end of a flight)."""


def _stop_once(signum, frame) -> None:
    for sig in STOP_SIGNALS:  # a handler, not SIG_IGN: one already pending would be
        signal.signal(sig, _ignore)  # reported "ignored due to race condition"
    raise KeyboardInterrupt if signum == signal.SIGINT else Stopped


def _ignore(signum, frame) -> None:
    pass


def stop_on_first_signal() -> None:
    """Install the stop-once handlers (main thread only; a signal already ignored, as
    ``uautopilot sitl`` starts its children ignoring SIGINT, stays ignored)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in STOP_SIGNALS:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, _stop_once)


def ignore_from_now() -> None:
    """From here to the process's end a stop signal changes nothing. A stop pending at this
    moment is taken first (``signal.signal`` runs pending handlers) and dropped: the work it
    would have stopped is done."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in STOP_SIGNALS:
        try:
            signal.signal(sig, signal.SIG_IGN)
        except (Stopped, KeyboardInterrupt):  # the pending stop, taken now: handlers are
            signal.signal(sig, signal.SIG_IGN)  # _ignore by now, so this one succeeds
