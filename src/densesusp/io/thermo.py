"""thermo.csv: one row per sample (step, time, strain, rate, η_r, stress split by force, pressure, temperatures).

The relative viscosity η/η0 = 1 + σ_xz/(η0 γ̇) is the column ``eta_r``. Tables written before it was named so hold
``viscosity`` (= η_r − 1) and ``viscosity_r`` (= η_r): :func:`read_thermo` returns them as ``eta_r`` (and drops the
old names, so that every reader sees one name; docs/data_model.md).

Rows are flushed as they are written, so a killed run loses nothing that was sampled. On resume the table is
truncated to the rows at or before the checkpoint step, so no sample is duplicated or lost. Lines end in ``\n``
(written and truncated as bytes), so a resumed table is byte-identical to an uninterrupted one.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..atomic import temporary

FIRST_COLUMNS = ["step", "time", "strain", "rate", "dt", "eta_r", "sigma_xz", "sigma_zx", "pressure", "temperature",
                 "temperature_rot"]


def _format(value) -> str:
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    v = float(value)
    return repr(v) if math.isfinite(v) else "nan"


class ThermoWriter:
    def __init__(self, path: str | Path, resume_step: int | None = None):
        self.path = Path(path)
        self.columns: list[str] | None = None
        if resume_step is not None and self.path.exists():
            truncate_after(self.path, resume_step)
            with open(self.path, newline="") as fh:
                header = next(csv.reader(fh), None)
            self.columns = header or None  # None: the header was lost with an interrupted first write
            self._fh = open(self.path, "a", newline="")
        else:
            self._fh = open(self.path, "w", newline="")
        self._writer = csv.writer(self._fh, lineterminator="\n")

    def write(self, row: dict) -> None:
        if self.columns is None:
            self.columns = [c for c in FIRST_COLUMNS if c in row] + sorted(c for c in row if c not in FIRST_COLUMNS)
            self._writer.writerow(self.columns)
        self._writer.writerow([_format(row.get(c, float("nan"))) for c in self.columns])
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


def truncate_after(path: Path, step: int) -> None:
    """Keep the header and the complete rows with ``step`` ≤ the given step (atomic rewrite, bytes unchanged)."""
    path = Path(path)
    lines = path.read_bytes().split(b"\n")
    lines.pop()  # b"" after the last newline, or a row cut by a kill (no newline at its end)
    keep = lines[:1]
    for line in lines[1:]:
        try:
            if int(line.split(b",", 1)[0]) <= step:
                keep.append(line)
        except ValueError:
            continue
    tmp = temporary(path)
    try:
        with open(tmp, "xb") as fh:  # no header left: empty, the writer starts anew
            fh.write(b"".join(line + b"\n" for line in keep))
        tmp.replace(path)
    except OSError as exc:  # a full disk: no half-written .tmp left behind, and the message names the table
        tmp.unlink(missing_ok=True)
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None


def _complete_rows(path: str | Path) -> tuple[list[str], list[list[str]], int]:
    """(header, the complete rows, how many cut rows were left out): a row is complete when its line ends in ``\n``
    and it has a cell per column (a write cut by a kill or a full disk leaves a shorter last line)."""
    with open(path, newline="") as fh:
        text = fh.read()
    lines = text.split("\n")
    cut = 1 if lines and lines[-1] else 0  # the text after the last newline: a row being written
    lines = lines[:-1]
    if not lines:
        raise StopIteration(f"thermo table {str(path)!r} has no header row")
    header = [h.strip() for h in next(csv.reader([lines[0]]))]
    rows = [r for r in csv.reader(lines[1:]) if r]
    complete = [r for r in rows if len(r) >= len(header)]
    return header, complete, cut + len(rows) - len(complete)


def cut_rows(path: str | Path) -> int:
    """How many rows of thermo.csv were cut while being written (left out by :func:`read_thermo`)."""
    return _complete_rows(path)[2]


def with_eta_r(columns: dict) -> dict:
    """Columns with the old viscosity names of an earlier thermo.csv as ``eta_r`` (``viscosity_r`` as it is,
    ``viscosity`` + 1), the old names dropped; a table with ``eta_r`` is returned unchanged."""
    if "eta_r" in columns or not {"viscosity", "viscosity_r"} & set(columns):
        return columns
    out = {k: v for k, v in columns.items() if k not in ("viscosity", "viscosity_r")}
    out["eta_r"] = (np.asarray(columns["viscosity_r"], dtype=float) if "viscosity_r" in columns
                    else 1.0 + np.asarray(columns["viscosity"], dtype=float))
    return out


def read_thermo(path: str | Path) -> dict[str, np.ndarray]:
    """thermo.csv as a dict of float columns, up to its last complete row (:func:`cut_rows` says how many were cut;
    non-numeric or missing cells are NaN; ``pandas.read_csv`` works too); an old table's ``viscosity``/``viscosity_r``
    read as ``eta_r`` (:func:`with_eta_r`)."""
    header, rows, _ = _complete_rows(path)
    data = np.full((len(rows), len(header)), np.nan)
    for k, row in enumerate(rows):
        for c, cell in enumerate(row[: len(header)]):
            try:
                data[k, c] = float(cell)
            except ValueError:
                pass
    return with_eta_r({name: data[:, c] for c, name in enumerate(header)})
