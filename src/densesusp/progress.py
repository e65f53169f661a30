"""Progress of runs and preparation stages on stderr: a tqdm bar on a terminal, a plain status line every
STATUS_INTERVAL seconds elsewhere (a batch job's log), nothing when off."""

from __future__ import annotations

import math
import sys
import time

import numpy as np

STATUS_INTERVAL = 30.0  # seconds between the plain status lines of a non-interactive run


class Progress:
    """Progress over steps (or strain, ``unit="strain"``) with the running relative viscosity ``eta_r`` (η/η0, the
    mean of the last 200 samples): a tqdm bar on
    a terminal; elsewhere (a batch job's log file) a plain status line every :data:`STATUS_INTERVAL` seconds and
    one at the end, instead of carriage-return redraws. ``total`` and positions count from the run's start."""

    def __init__(self, total: float, initial: float, enabled: bool, label: str = "shear", unit: str = "step",
                 interactive: bool | None = None):
        self.bar = None
        self.plain = False
        self.total, self.label, self.unit = total, label, unit
        self._first = self._last = initial
        self._visc: list[float] = []
        if not (enabled and total > 0):
            return
        if sys.stderr.isatty() if interactive is None else interactive:
            from tqdm.auto import tqdm

            fmt = {"bar_format": "{l_bar}{bar}| {n:.3f}/{total:.3f} strain [{elapsed}<{remaining}{postfix}]"}
            self.bar = tqdm(total=total, initial=initial, desc=label, unit=unit, dynamic_ncols=True,
                            file=sys.stderr, smoothing=0.05, mininterval=0.5, **(fmt if unit == "strain" else {}))
        else:
            self.plain = True
            self._t0 = time.monotonic()
            self._next = self._t0 + STATUS_INTERVAL

    def update(self, position: float, row: dict | None = None) -> None:
        if self.bar is None and not self.plain:
            return
        if row is not None and math.isfinite(row.get("eta_r", math.nan)):
            self._visc.append(row["eta_r"])
            del self._visc[:-200]
        if self.bar is not None:
            self.bar.update(position - self._last)
            if row is not None and self._visc:
                self.bar.set_postfix(strain=f"{row['strain']:.3f}", eta_r=f"{np.mean(self._visc):.1f}", refresh=False)
        self._last = position
        if self.plain and time.monotonic() >= self._next:
            self._status()
            self._next = time.monotonic() + STATUS_INTERVAL

    def _status(self) -> None:
        elapsed = time.monotonic() - self._t0
        done = self._last - self._first
        speed = done / elapsed if elapsed > 0 else 0.0
        left = (self.total - self._last) / speed if speed > 0 else math.nan
        line = (f"{self.label}: {self._last:.4g}/{self.total:.4g} {self.unit} "
                f"({100.0 * self._last / self.total:.0f} %), elapsed {_hms(elapsed)}, remaining {_hms(left)}")
        if self._visc:
            line += f", eta_r {np.mean(self._visc):.1f}"
        print(line, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.plain and self._last > self._first:
            self._status()


def _hms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    return f"{seconds // 3600:d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"
