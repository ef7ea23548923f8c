"""The CSV format of a user's centre line (docs/tracks.md, "The CSV format").

One point a line, comma-separated, in metres (before ``scale``).  Lines starting with
``#`` are comments, except that a comment line before the first point that names the
columns is the header (the TUM race-track database writes ``# x_m,y_m,w_tr_right_m,
w_tr_left_m``).  A header names the columns; without one the first two columns are
x and y.  Columns by name (case-insensitive):

=====================================  ==============================================
``x``, ``x_m``; ``y``, ``y_m``          the centre line [m]: required
``w_tr_right_m``, ``w_right_m``,        distance from the centre line to the right and
``w_right``; ``w_tr_left_m``,           left edges of the track [m]: used, the smaller
``w_left_m``, ``w_left``                of the two is the half-width that bounds the
                                        fit's deviation (``max_deviation``)
``width``, ``width_m``                  the full track width [m]: half of it is used
                                        the same way
anything else                           read past and ignored; :class:`TrackCsv` names
                                        the ignored columns (the path's description
                                        and the run's summary carry them)
=====================================  ==============================================
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path as FilePath

import numpy as np

X_NAMES = ("x", "x_m")
Y_NAMES = ("y", "y_m")
RIGHT_NAMES = ("w_tr_right_m", "w_right_m", "w_right")
LEFT_NAMES = ("w_tr_left_m", "w_left_m", "w_left")
WIDTH_NAMES = ("width", "width_m")


@dataclasses.dataclass(frozen=True, eq=False)
class TrackCsv:
    """What a centre-line CSV holds.

    Attributes
    ----------
    points : ndarray (n, 2)
        x, y [m] as written (``scale`` is applied by :class:`SplinePath`).
    half_width : ndarray (n,) or None
        The track's half-width at each point [m] (the smaller of the right and left
        widths, or half the full width), if the file has width columns.
    columns : dict
        ``{"x": name, "y": name, "width": [names] or None}``: the columns used.
    ignored : tuple of str
        Columns read past (named by the header, or ``column 3`` ... without one).
    """

    points: np.ndarray
    half_width: np.ndarray | None
    columns: dict
    ignored: tuple[str, ...]

    def describe(self) -> dict:
        return {"columns_used": self.columns, "columns_ignored": list(self.ignored)}


def _find(names: list[str], candidates: tuple[str, ...]) -> int | None:
    return next((names.index(c) for c in candidates if c in names), None)


def read_track_csv(file: str | FilePath) -> TrackCsv:
    """Read a centre line (the format: the module docstring).

    Raises ``ValueError`` naming the file and the line of a value that is not a
    number, a header without x and y, a negative or non-finite width.
    """
    file = FilePath(file)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"{file}: cannot read the points ({exc.strerror})") from None
    lines = list(enumerate(csv.reader(text.splitlines()), start=1))
    header: list[str] | None = None
    rows = []
    for i, r in lines:
        if not r or not "".join(r).strip():
            continue
        if r[0].lstrip().startswith("#"):
            if header is None and not rows:  # a commented header names the columns
                cells = [r[0].lstrip()[1:].strip(), *r[1:]]
                names = [c.strip().lower() for c in cells]
                if _find(names, X_NAMES) is not None and _find(names, Y_NAMES) is not None:
                    header = names
            continue
        rows.append((i, r))
    if rows and header is None:
        first = [c.strip().lower() for c in rows[0][1]]
        try:
            [float(c) for c in first[:2]]
        except ValueError:
            header = first
            rows = rows[1:]
    if not rows:
        raise ValueError(f"{file}: no points")
    if header is not None:
        ix, iy = _find(header, X_NAMES), _find(header, Y_NAMES)
        if ix is None or iy is None:
            raise ValueError(f"{file}: the header {','.join(header)!r} names no x and y "
                             f"columns (x: {' or '.join(X_NAMES)}; y: {' or '.join(Y_NAMES)})")
        names = header
    else:
        ix, iy = 0, 1
        names = [f"column {k + 1}" for k in range(max(len(r) for _, r in rows))]
    iw = [j for j in (_find(names, RIGHT_NAMES), _find(names, LEFT_NAMES)) if j is not None]
    ifull = _find(names, WIDTH_NAMES)
    used = {ix, iy, *iw, *([ifull] if ifull is not None and not iw else [])}
    pts, widths = [], []
    for line, r in rows:
        try:
            pts.append((float(r[ix]), float(r[iy])))
            if iw:
                widths.append(min(float(r[j]) for j in iw))
            elif ifull is not None:
                widths.append(0.5 * float(r[ifull]))
        except (ValueError, IndexError):
            what = "x, y" + (", the width" if iw or ifull is not None else "")
            raise ValueError(f"{file}:{line}: expected numbers {what} (columns "
                             f"{', '.join(names[j] for j in sorted(used))}), got "
                             f"{','.join(r)!r}") from None
    out = np.array(pts, dtype=float)
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{file}: every coordinate must be finite")
    half = None
    if widths:
        half = np.array(widths, dtype=float)
        bad = np.flatnonzero(~np.isfinite(half) | (half <= 0))
        if bad.size:
            raise ValueError(f"{file}:{rows[bad[0]][0]}: the track width must be a finite "
                             f"number > 0, got {half[bad[0]]!r}")
    width_cols = ([names[j] for j in iw] if iw
                  else [names[ifull]] if ifull is not None else None)
    ignored = tuple(n for j, n in enumerate(names) if j not in used)
    return TrackCsv(out, half, {"x": names[ix], "y": names[iy], "width": width_cols}, ignored)


def read_points_csv(file: str | FilePath) -> np.ndarray:
    """The x, y columns of a CSV file as an (n, 2) array (:func:`read_track_csv`)."""
    return read_track_csv(file).points
