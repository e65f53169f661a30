"""The shape every analysis class shares: parameters in ``__init__``, ``compute(system)`` returns self, results are
read-only properties that refuse to be read before a compute, and a trajectory driver over frames.

- :class:`Compute` (after freud's ``_Compute``): ``compute(system, **kwargs)`` turns ``system`` into a
  :class:`~densesusp.analysis.frame.Frame` (:func:`as_frame`) and calls the subclass's ``_compute(frame, ...)``;
  reading a result before that raises :class:`~densesusp.errors.NotComputedError` naming the class, the property and
  what to call (not ``AttributeError: _q6``); ``repr`` lists the constructor's parameters and their values.
- :class:`Result` is a result slot: declared in the class body (``q6 = Result("per-particle q6 (N)")``), written
  only inside ``_compute`` (``self.q6 = ...``), read as an attribute. :func:`computed` guards a derived property.
- :func:`as_frame` accepts what freud's ``compute(system)`` accepts: a densesusp ``Frame``, a ``gsd.hoomd.Frame``,
  a freud ``NeighborQuery`` (``freud.locality.AABBQuery``, ``LinkCell``: its box and points; the query itself is
  reused), or a ``(box, points)`` pair, the points in the HOOMD/freud convention (centred box) and the box a
  :class:`~densesusp.box.LeesEdwardsBox`, a ``freud.box.Box``, a GSD box ``[Lx, Ly, Lz, xy, xz, yz]``, three lengths
  or one (cubic). A box with xy or yz tilt is refused (the Lees–Edwards box only shears x along z).
- ``compute`` refuses a keyword its class does not take with one line naming the class and what it takes (not a
  ``TypeError`` about a private method). Where freud's own ``compute`` takes ``neighbors=`` (RDF3D, SteinhardtOrder,
  LayerBondOrder, ContactNetwork), ours does too: :func:`neighbor_bonds` reads a ``freud.locality.NeighborList``,
  a dict of freud query arguments (``{"num_neighbors": 12}``, ``{"r_max": 1.5}``) or an (Nb, 2) array of pairs.
- :class:`TrajectoryAnalysis` (after MDAnalysis's ``AnalysisBase``): ``run(trajectory, start, stop, step)`` calls
  ``_prepare()``, ``_single_frame(frame)`` for each selected frame and ``_conclude()``; ``frames`` holds the indices
  and ``results`` (a :class:`Results`: a dict read by attribute, as MDAnalysis's) what the subclass computed.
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


def _from_gsd_box(values) -> LeesEdwardsBox:
    lx, ly, lz, xy, xz, yz = (float(v) for v in values)
    if xy != 0 or yz != 0:
        raise InputError(f"box: xy = {xy:g}, yz = {yz:g}: a Lees–Edwards box shears x along z only (xz tilt); "
                         "xy and yz must be 0")
    if lz == 0:
        raise InputError("box: a 2D box (Lz = 0) is not allowed: the suspension is three-dimensional")
    check_lengths((lx, ly, lz), "box")
    try:
        return LeesEdwardsBox.from_gsd([lx, ly, lz, xy, xz, yz])
    except ValueError as exc:  # a non-finite xz
        raise InputError(str(exc)) from None


def _box_from(box) -> LeesEdwardsBox:
    if isinstance(box, LeesEdwardsBox):
        return box
    if hasattr(box, "Lx") and hasattr(box, "xz"):  # freud.box.Box
        return _from_gsd_box([box.Lx, box.Ly, box.Lz, box.xy, box.xz, box.yz])
    try:
        arr = np.asarray(box, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.size == 6:
        return _from_gsd_box(arr)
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
    if hasattr(system, "box") and hasattr(system, "points") and hasattr(system, "query"):  # freud NeighborQuery
        frame = as_frame((system.box, system.points))
        frame.cached("aabb", lambda: system)  # reuse the caller's query (same box, same points, same indices)
        frame.cached("freud_pos", lambda: np.asarray(system.points, dtype=np.float32))
        return frame
    if isinstance(system, (tuple, list)) and len(system) == 2:
        box = _box_from(system[0])
        points = check_points(system[1], "points", "point")
        return Frame(box.from_gsd_positions(points), box)
    raise InputError(f"system: expected a densesusp Frame, a gsd.hoomd.Frame, a freud NeighborQuery or a (box, points) "
                     f"pair, got {type(system).__name__}")


def neighbor_bonds(frame: Frame, neighbors, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Bonds (i, j) from ``neighbors``: a freud ``NeighborList`` (query point i, point j), a dict of freud query
    arguments applied to the frame's own points (self excluded), or an (Nb, 2) integer array. ``name`` (the class)
    goes into the one-line refusal of anything else or of indices outside the frame."""
    if isinstance(neighbors, dict):
        args = dict(neighbors)
        args.setdefault("exclude_ii", True)
        try:
            nl = frame.aabb_query().query(frame.freud_positions(), args).toNeighborList()
        except (TypeError, ValueError, RuntimeError) as exc:
            raise InputError(f"{name}.compute: neighbors = {neighbors!r} is not a valid freud query "
                             f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
        i, j = np.asarray(nl.query_point_indices), np.asarray(nl.point_indices)
    elif hasattr(neighbors, "query_point_indices") and hasattr(neighbors, "point_indices"):  # freud NeighborList
        i, j = np.asarray(neighbors.query_point_indices), np.asarray(neighbors.point_indices)
    else:
        try:
            pairs = np.asarray(neighbors)
        except (TypeError, ValueError):
            pairs = np.zeros((0, 0))
        if pairs.ndim != 2 or pairs.shape[1] != 2 or not np.issubdtype(pairs.dtype, np.integer):
            raise InputError(f"{name}.compute: neighbors must be a freud NeighborList, a dict of freud query "
                             f"arguments or an (Nb, 2) integer array of pairs, got {type(neighbors).__name__}"
                             + (f" of shape {pairs.shape}" if pairs.ndim else ""))
        i, j = pairs[:, 0], pairs[:, 1]
    i, j = i.astype(np.int64), j.astype(np.int64)
    if len(i) and (min(i.min(), j.min()) < 0 or max(i.max(), j.max()) >= frame.n):
        raise InputError(f"{name}.compute: neighbors index particles outside 0 … {frame.n - 1} (the system has "
                         f"{frame.n}); a NeighborList must be built on the same points")
    return i, j


def freud_neighbors(frame: Frame, neighbors, name: str):
    """``neighbors`` as freud's ``compute(..., neighbors=)`` takes it: a NeighborList or a dict of query arguments as
    given (checked against the frame), an (Nb, 2) array of pairs as a NeighborList with the Lees–Edwards
    minimum-image bond vectors (sorted by query point, as freud requires)."""
    import freud

    if isinstance(neighbors, dict):
        neighbor_bonds(frame, neighbors, name)  # a bad query is refused here, in one line
        return dict(neighbors)
    i, j = neighbor_bonds(frame, neighbors, name)
    if hasattr(neighbors, "query_point_indices"):
        return neighbors
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    vectors = frame.box.minimum_image(frame.positions[j] - frame.positions[i])
    return freud.locality.NeighborList.from_arrays(frame.n, frame.n, i, j, vectors.astype(np.float32))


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
        """Compute on ``system`` (Frame, gsd.hoomd.Frame, freud NeighborQuery or (box, points)); returns self."""
        self._check_keywords(kwargs)
        return self._guarded(self._compute, as_frame(system), **kwargs)

    def _check_keywords(self, kwargs) -> None:
        """Refuse keywords ``_compute`` does not take, in one line naming the public ``compute`` and what it takes."""
        params = inspect.signature(self._compute).parameters
        if any(p.kind == p.VAR_KEYWORD for p in params.values()):
            return
        taken = [p for p in list(params)[1:]]
        unknown = [k for k in kwargs if k not in taken]
        if unknown:
            offers = ("system and " + ", ".join(f"{k}=" for k in taken)) if taken else "only system"
            raise InputError(f"{type(self).__name__}.compute: {'=, '.join(unknown)}= is not accepted (it takes "
                             f"{offers})")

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

    def _axes(self, ax):
        """The axes a ``plot(ax)`` draws into: ``ax``, or a new one on a backend-free figure (plots/canvas.py).
        Reading a result first refuses a plot before compute() (NotComputedError)."""
        if ax is not None:
            return ax
        from ..plots.canvas import subplots

        return subplots(figsize=(6.5, 4), constrained_layout=True)[1]

    def __repr__(self) -> str:
        params = [p for p in inspect.signature(type(self).__init__).parameters.values()
                  if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
        args = ", ".join(f"{p.name}={_short(getattr(self, p.name))}" for p in params if hasattr(self, p.name))
        return f"{type(self).__name__}({args})"


class Results(dict):
    """What a :class:`TrajectoryAnalysis` computed (MDAnalysis's ``Results``): a dict whose keys are also
    attributes (``ana.results.per_frame`` is ``ana.results["per_frame"]``); a missing one is an AttributeError naming
    the keys there are. A name of a dict method (``values``, ``items``, ...) is refused, as MDAnalysis does: it would
    read back as the method."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"results has no {name!r} (it holds {sorted(self) or 'nothing yet: call run()'})") \
                from None

    def __setattr__(self, name, value):
        if hasattr(dict, name):
            raise InputError(f"results.{name} is not allowed: {name!r} is a dict method's name; choose another")
        self[name] = value


class TrajectoryAnalysis:
    """Apply an analysis to frames ``start:stop:step`` of a trajectory (run directory or .gsd file).

    Subclasses implement ``_single_frame(frame)`` and optionally ``_prepare()`` and ``_conclude()``, and store what
    they compute in ``self.results`` (a :class:`Results`, emptied by each ``run``); ``run`` returns self.
    ``frame_index`` is the trajectory index of the frame being analysed, ``frames`` the indices.
    """

    def __init__(self):
        self.results = Results()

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
        self.results = Results()
        self._prepare()
        for index, frame in zip(self.frames, read_frames(path, start, stop, step)):
            self.frame_index = index
            self._single_frame(frame)
            if progress is not None:
                progress(frame)
        self._conclude()
        return self
