"""What a flight or a replay has done so far: a progress bar on the terminal (tqdm, on stderr)
and the line printed when Ctrl-C stops it.

The bar shows simulated (or vehicle) time, the mission items reached and the real-time
factor; it appears only after ``DELAY_S`` of wall time (a short flight prints nothing more)
and only when both stdout and stderr are terminals and the output is not ``--json``
(``wanted``). Whatever is shown, ``Progress`` keeps the latest figures for ``interrupted``.
"""

from __future__ import annotations

import sys
import time

#: no bar for what ends sooner than this (wall time, s)
DELAY_S = 2.0
#: redraw at most this often (wall time, s): the flight loop calls ``update`` every step
_REDRAW_S = 0.2


def wanted(as_json: bool, stdout=None, stderr=None) -> bool:
    """A bar only for a person at a terminal: not with --json, not into a pipe or a file."""
    stdout = sys.stdout if stdout is None else stdout
    stderr = sys.stderr if stderr is None else stderr
    return not as_json and _isatty(stdout) and _isatty(stderr)


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or closed
        return False


class Progress:
    """The latest sim time and items reached (``update``), drawn as a bar if ``show``.

    ``items_total``: the mission's items (None for a replay: no item count).
    ``what``: the bar's label ("fly", "sitl", "replay"); ``clock``: "sim" or "vehicle".
    """

    def __init__(
        self,
        what: str,
        items_total: int | None,
        *,
        show: bool,
        clock: str = "sim",
        stream=None,
    ) -> None:
        self.what, self.items_total, self.clock = what, items_total, clock
        self.sim_time_s = 0.0
        self.items_reached = 0
        self._wall0 = time.monotonic()
        self._next_draw = self._wall0 + DELAY_S  # the bar is made at the first draw
        self._show = show
        self._stream = stream
        self._bar = None

    def _make_bar(self):
        # made when first drawn, not with tqdm's own delay: a bar drawn by refresh() inside
        # tqdm's delay counts as never shown, and close() then leaves it on the screen
        from tqdm import tqdm

        return tqdm(
            total=self.items_total,
            desc=self.what,
            unit="item",
            file=sys.stderr if self._stream is None else self._stream,
            bar_format="{desc}: {n_fmt}/{total_fmt} items |{bar}|{postfix}"
            if self.items_total is not None
            else "{desc}{postfix}",
            leave=False,  # cleared at the end: the summary follows on a clean line
            dynamic_ncols=True,
        )

    def update(self, sim_time_s: float, items_reached: int | None = None) -> None:
        self.sim_time_s = sim_time_s
        if items_reached is not None:
            self.items_reached = items_reached
        if not self._show:
            return
        now = time.monotonic()
        if now < self._next_draw:
            return
        self._next_draw = now + _REDRAW_S
        if self._bar is None:
            self._bar = self._make_bar()
        if self.items_total is not None:
            self._bar.n = self.items_reached
        self._bar.set_postfix_str(self._figures(now), refresh=True)

    def _figures(self, now: float) -> str:
        wall = now - self._wall0
        rate = f", {self.sim_time_s / wall:.1f}x real time" if wall > 0.5 else ""
        return f"{self.clock} time {self.sim_time_s:.1f} s{rate}"

    def close(self) -> None:
        self._show = False
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def interrupted(self) -> str:
        """The one line for Ctrl-C: "interrupted at sim time 12.3 s, 2 of 8 items reached"."""
        text = f"interrupted at {self.clock} time {self.sim_time_s:.1f} s"
        if self.items_total is not None:
            text += f", {self.items_reached} of {self.items_total} items reached"
        return text


class FlyObserver:
    """``sim.flight.fly_mission``'s observer feeding a Progress: sim time each step, items
    reached from the guidance's ItemReached events."""

    def __init__(self, progress: Progress) -> None:
        from uautopilot.vehicles.events import ItemReached

        self._progress = progress
        self._item_reached = ItemReached
        self._reached: set[int] = set()

    def __call__(self, t, state, u, guidance_output, controller, dt) -> None:
        for ev in guidance_output.events:
            if isinstance(ev, self._item_reached):
                self._reached.add(ev.seq)
        self._progress.update(t + dt, len(self._reached))
