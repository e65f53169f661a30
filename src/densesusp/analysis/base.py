"""The shape every analysis class shares: parameters in ``__init__``, ``compute(system)`` returns self, results are
read-only properties that refuse to be read before a compute, and a trajectory driver over frames.

- :class:`Compute` (after freud's ``_Compute``): ``compute(system, **kwargs)`` turns ``system`` into a
  :class:`~densesusp.analysis.frame.Frame` (:func:`as_frame`) and calls the subclass's ``_compute(frame, ...)``;
  reading a result before that raises :class:`~densesusp.errors.NotComputedError` naming the class, the property and
  what to call (not ``AttributeError: _q6``); ``repr`` lists the constructor's parameters and their values.
- :class:`Result` is a result slot: declared in the class body (``q6 = Result("per-particle q6 (N)")``), written
  only inside ``_compute`` (``self.q6 = ...``), read as an attribute. :func:`computed` guards a derived property.
- :func:`as_frame` accepts what freud's ``compute(system)`` accepts: a densesusp ``Frame``, a ``gsd.hoomd.Frame``,
  or a ``(box, points)`` pair, the points in the HOOMD/freud convention (centred box) and the box a
  :class:`~densesusp.box.LeesEdwardsBox`, a ``freud.box.Box``, a GSD box ``[Lx, Ly, Lz, xy, xz, yz]``, three lengths
  or one (cubic).
- :class:`TrajectoryAnalysis` (after MDAnalysis's ``AnalysisBase``): ``run(trajectory, start, stop, step)`` calls
  ``_prepare()``, ``_single_frame(frame)`` for each selected frame and ``_conclude()``; ``frames`` holds the indices.
"""

from __future__ import annotations

import functools
import inspect
from pathlib import Path

import numpy as np

from ..box import LeesEdwardsBox
from ..errors import InputError, NotComputedError
from ..validation import check_lengths, check_points
from .frame import Frame, frame_from_gsd, gsd_length, read_frames, resolve_trajectory


def _box_from(box) -> LeesEdwardsBox:
    if isinstance(box, LeesEdwardsBox):
        return box
    if hasattr(box, "Lx") and hasattr(box, "xz"):  # freud.box.Box
        return LeesEdwardsBox.from_gsd([box.Lx, box.Ly, box.Lz, box.xy, box.xz, box.yz])
    try:
        arr = np.asarray(box, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.size == 6:
        check_lengths(arr[:3], "box")
        try:
            return LeesEdwardsBox.from_gsd(arr)
        except ValueError as exc:  # an xy or yz tilt, a non-finite xz
            raise InputError(str(exc)) from None
    if arr.size in (1, 3):
        lengths = np.broadcast_to(arr, (3,))
        check_lengths(lengths, "box")
        return LeesEdwardsBox(*map(float, lengths))
    raise InputError(f"box: expected a LeesEdwardsBox, a freud.box.Box, [Lx, Ly, Lz, xy, xz, yz], three lengths or "
                     f"one, got {box!r}")


def as_frame(system) -> Frame:
    """A :class:`Frame` from a Frame, a ``gsd.hoomd.Frame`` or a ``(box, points)`` pair (see the module docstring)."""
    if isinstance(system, Frame):
        return system
    if hasattr(system, "configuration") and hasattr(system, "particles"):  # gsd.hoomd.Frame
        return frame_from_gsd(system)
    if isinstance(system, (tuple, list)) and len(system) == 2:
        box = _box_from(system[0])
        points = check_points(system[1], "points", "point")
        return Frame(box.from_gsd_positions(points), box)
    raise InputError(f"system: expected a densesusp Frame, a gsd.hoomd.Frame or a (box, points) pair, "
                     f"got {type(system).__name__}")


class Result:
    """A result slot of a :class:`Compute` subclass: set inside ``_compute``, read-only outside, guarded."""

    def __init__(self, doc: str = ""):
        self.__doc__ = doc

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        try:
            return obj.__dict__["_results"][self.name]
        except KeyError:
            raise NotComputedError(f"{type(obj).__name__}.{self.name} is not computed yet: call "
                                   f"{type(obj).__name__}(...).compute(system) first") from None

    def __set__(self, obj, value):
        if not obj.__dict__.get("_computing"):
            raise AttributeError(f"{type(obj).__name__}.{self.name} is a result of compute() and cannot be set")
        obj.__dict__.setdefault("_results", {})[self.name] = value


def computed(fn):
    """A property derived from results: refuses (with the class, the name and what to call) before compute()."""

    @functools.wraps(fn)
    def getter(self):
        if not self.__dict__.get("_called_compute"):
            name = type(self).__name__
            raise NotComputedError(f"{name}.{fn.__name__} is not computed yet: call {name}(...).compute(system) first")
        return fn(self)

    return property(getter)


def _short(value) -> str:
    """repr of a parameter, arrays longer than a few values as their range and length."""
    if isinstance(value, np.ndarray) and value.size > 4:
        return f"array({value.min():g}..{value.max():g}, n={value.size})"
    return repr(value)


class Compute:
    """Base of the analysis classes (see the module docstring). Subclasses implement ``_compute(frame, ...)``."""

    def compute(self, system, **kwargs):
        """Compute on ``system`` (Frame, gsd.hoomd.Frame or (box, points)); returns self."""
        return self._guarded(self._compute, as_frame(system), **kwargs)

    def _guarded(self, fn, *args, **kwargs):
        """Run ``fn`` with the result slots open for writing; mark the object computed; return self."""
        self.__dict__["_results"] = {}
        self.__dict__["_called_compute"] = False
        self.__dict__["_computing"] = True
        try:
            fn(*args, **kwargs)
        finally:
            self.__dict__["_computing"] = False
        self.__dict__["_called_compute"] = True
        return self

    def _compute(self, frame: Frame, **kwargs) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def computed(self) -> bool:
        """Whether compute() has run."""
        return bool(self.__dict__.get("_called_compute"))

    def __repr__(self) -> str:
        params = [p for p in inspect.signature(type(self).__init__).parameters.values()
                  if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
        args = ", ".join(f"{p.name}={_short(getattr(self, p.name))}" for p in params if hasattr(self, p.name))
        return f"{type(self).__name__}({args})"


class TrajectoryAnalysis:
    """Apply an analysis to frames ``start:stop:step`` of a trajectory (run directory or .gsd file).

    Subclasses implement ``_single_frame(frame)`` and optionally ``_prepare()`` and ``_conclude()``; ``run``
    returns self. ``frame_index`` is the trajectory index of the frame being analysed, ``frames`` the indices.
    """

    def _prepare(self) -> None:
        pass

    def _single_frame(self, frame: Frame) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _conclude(self) -> None:
        pass

    def run(self, trajectory, start: int = 0, stop: int | None = None, step: int = 1, progress=None):
        """Analyse frames ``start:stop:step`` (Python slice semantics); ``progress`` a callable(frame) or None."""
        path = resolve_trajectory(trajectory)
        if not isinstance(step, int) or step < 1:
            raise InputError(f"step (stride) = {step!r} is not allowed: an integer >= 1")
        self.trajectory = Path(path)
        self.n_frames_total = gsd_length(path)
        self.frames = list(range(*slice(start, stop, step).indices(self.n_frames_total)))
        if not self.frames:
            raise InputError(f"{path}: no frames selected ({self.n_frames_total} frames, start={start}, "
                             f"stop={stop}, stride={step})")
        self._prepare()
        for index, frame in zip(self.frames, read_frames(path, start, stop, step)):
            self.frame_index = index
            self._single_frame(frame)
            if progress is not None:
                progress(frame)
        self._conclude()
        return self
