"""Parquet tables (pyarrow): written atomically, with units as field metadata, merged by
streaming one file at a time."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .files import atomic_path


def to_table(columns: dict, units: dict | None = None, metadata: dict | None = None) -> pa.Table:
    """Columns (name -> 1-D array) -> a pyarrow table; ``units`` become each field's
    ``unit`` metadata, ``metadata`` the schema's ``flightdyn`` metadata (JSON)."""
    units = units or {}
    fields, arrays = [], []
    for name, values in columns.items():
        arr = pa.array(np.asarray(values)) if not isinstance(values, pa.Array) else values
        meta = {b"unit": units[name].encode()} if units.get(name) else None
        fields.append(pa.field(name, arr.type, metadata=meta))
        arrays.append(arr)
    schema_meta = {b"flightdyn": json.dumps(metadata).encode()} if metadata else None
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=schema_meta))


def write_table(path: str | Path, table: pa.Table, *, compression: str = "zstd") -> Path:
    """Write ``table`` to ``path`` atomically (a crash leaves no partial file)."""
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression=compression)
    return Path(path)


def read_table(path: str | Path, columns: list[str] | None = None) -> pa.Table:
    return pq.read_table(path, columns=columns)


def read_metadata(path: str | Path) -> dict:
    """The ``flightdyn`` schema metadata of a file written by :func:`to_table`."""
    meta = pq.read_schema(path).metadata or {}
    raw = meta.get(b"flightdyn")
    return json.loads(raw) if raw else {}


def units_of(path: str | Path) -> dict[str, str]:
    """Column name -> unit of a Parquet file."""
    schema = pq.read_schema(path)
    return {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in schema}


def concatenate(paths: Iterable[str | Path], out: str | Path, *, keep=None,
                metadata: dict | None = None, compression: str = "zstd") -> int:
    """Stream the rows of ``paths`` (same schema) into one file ``out``, one input file in
    memory at a time; ``keep(table) -> boolean mask`` filters rows.  Returns the row count."""
    rows = 0
    with atomic_path(out) as tmp:
        writer = None
        try:
            for path in paths:
                table = pq.read_table(path)
                if keep is not None:
                    table = table.filter(pa.array(keep(table)))
                if writer is None:
                    schema = table.schema
                    if metadata:
                        schema = schema.with_metadata(
                            {**(schema.metadata or {}), b"flightdyn": json.dumps(metadata).encode()})
                    writer = pq.ParquetWriter(tmp, schema, compression=compression)
                writer.write_table(table.cast(writer.schema))
                rows += table.num_rows
        finally:
            if writer is not None:
                writer.close()
    return rows
