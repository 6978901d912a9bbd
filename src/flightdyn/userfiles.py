"""Reading the files a user names: regular files only (a named pipe would block, /dev/zero
never ends), of bounded size, decoded as UTF-8 with or without a byte-order mark; every
problem is an :class:`~flightdyn.errors.InputError` naming the file.  CSV tables of numbers
(input time series, flight data) are read by :class:`UserCsv`."""

from __future__ import annotations

import csv
import io
import json
import os
import stat
from pathlib import Path

import numpy as np

from .errors import InputError

MAX_INPUT_BYTES = 256 * 1024 * 1024


def read_user_text(path: str | Path, *, what: str = "file",
                   max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The text of ``path``; ``what`` names the kind of file in the messages."""
    path = Path(path)
    raw = read_user_bytes(path, what=what, max_bytes=max_bytes)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise InputError(f"{what} is not UTF-8 text (byte {exc.start + 1}: "
                         f"0x{raw[exc.start]:02x})", file=str(path), line=line) from None


def read_user_bytes(path: str | Path, *, what: str = "file",
                    max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of ``path`` (a regular file of at most ``max_bytes``), for readers that
    decode themselves (XML)."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{what} not found", file=str(path)) from None
    except (OSError, ValueError) as exc:              # ValueError: a NUL in the name
        raise InputError(f"cannot read {what}: {getattr(exc, 'strerror', None) or exc}",
                         file=_shown(path)) from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"cannot read {what}: it is a directory", file=str(path))
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"cannot read {what}: not a regular file (a device, pipe or "
                         "socket)", file=str(path))
    if st.st_size > max_bytes:
        raise InputError(f"{what} is {st.st_size:,} bytes, more than the {max_bytes:,} "
                         "allowed", file=str(path))
    try:
        with open(path, "rb") as fh:
            raw = fh.read(max_bytes + 1)
    except OSError as exc:
        raise InputError(f"cannot read {what}: {exc.strerror or exc}", file=str(path)) from None
    return raw


def read_sidecar(path: str | Path):
    """The parsed JSON sidecar of file ``path`` (the same name with ``.json``), None when
    there is none."""
    sidecar = Path(path).with_suffix(".json")
    if not sidecar.exists():
        return None
    try:
        return json.loads(sidecar.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"unreadable units sidecar: {exc}", file=str(sidecar)) from None


class UserCsv:
    """A CSV file of numbers: a header row of ``name`` or ``name [unit]`` cells (``names``
    and ``units``, '' where the header gives none), then data rows, blank ones skipped.
    Its JSON sidecar (the same name with ``.json``, as ``simulate -o`` writes it) is
    :meth:`sidecar`.  ``what`` names the kind of file and ``rows_needed`` what must follow
    the header in the messages."""

    def __init__(self, path: str | Path, *, what: str, rows_needed: str = "data rows"):
        self.path = Path(path)
        text = read_user_text(self.path, what=what)
        self._rows = list(csv.reader(io.StringIO(text, newline="")))
        if len(self._rows) < 2:
            raise InputError(f"{what} needs a header row and {rows_needed}",
                             file=str(self.path))
        self.names, self.units = [], []
        for cell in self._rows[0]:
            name, _, unit = cell.strip().partition("[")
            self.names.append(name.strip())
            self.units.append(unit.rstrip("] ").strip())

    def values(self, columns=None, *, blank: float | None = None) -> np.ndarray:
        """The numbers in ``columns`` (indices, all by default) of every data row, (rows x
        columns); an empty cell reads as ``blank`` (None: it is not a number).  A row of
        the wrong length or a cell that is not a number is named by its line."""
        columns = list(range(len(self.names)) if columns is None else columns)
        data = []
        for n, row in enumerate(self._rows[1:], start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != len(self.names):
                raise InputError(f"row has {len(row)} values, the header has "
                                 f"{len(self.names)}", file=str(self.path), line=n)
            try:
                data.append([blank if blank is not None and not row[j].strip()
                             else float(row[j]) for j in columns])
            except ValueError:
                raise InputError(f"non-numeric value in row {row}", file=str(self.path),
                                 line=n) from None
        return np.array(data, dtype=float).reshape(-1, len(columns))

    def sidecar(self):
        """The parsed JSON sidecar, None when there is none."""
        return read_sidecar(self.path)

    def sidecar_units(self) -> dict[str, str]:
        """{column: unit} of the sidecar's ``columns`` list (empty without a sidecar)."""
        meta = self.sidecar()
        if meta is None:
            return {}
        try:
            return {c["name"]: c.get("unit", "") for c in meta.get("columns", [])}
        except (KeyError, TypeError, AttributeError) as exc:
            raise InputError(f"unreadable units sidecar: {exc}",
                             file=str(self.path.with_suffix(".json"))) from None


def _shown(path: Path) -> str:
    text = str(path).replace("\0", "\\0")
    return text if len(text) <= 120 else text[:60] + "..." + text[-40:]
