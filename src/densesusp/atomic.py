"""Temporary files of the atomic writes: a file is written whole to ``NAME.tmp`` and then renamed over ``NAME``.

Whatever already stands under the temporary name — a half-written file of a killed run, or a symbolic link that
someone left there — is removed first and never written through (removing a link leaves its target untouched), and
the temporary is then created exclusively (open mode ``"x"``: a link or file that appears in between is refused, not
followed). So a write of a run directory never lands outside it.
"""

from __future__ import annotations

from pathlib import Path


def temporary(path: str | Path) -> Path:
    """The free temporary sibling ``NAME.tmp`` of ``path``: to be opened with mode ``"x"`` (or ``"xb"``)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.unlink(missing_ok=True)
    return tmp
