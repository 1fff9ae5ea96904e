"""The campaign's results: a Parquet dataset written incrementally, one row per flight.

``DIR/flights.parquet`` is a directory of Parquet part files with one schema
(:data:`SCHEMA`), one dataset: ``pd.read_parquet("DIR/flights.parquet")``
reads it, and so does DuckDB's ``read_parquet('DIR/flights.parquet/*.parquet')``.
Each batch of finished flights is one part file, written under a hidden
temporary name in the same folder and renamed into place
(:func:`quadlab.io.writing.atomic_path`), so a reader, or a campaign killed at any
moment, never sees half a file.  The ``flight`` column is the key: a resumed
campaign flies only the numbers missing from the dataset, and
:func:`read_rows` keeps each flight once.

Examples
--------
>>> import tempfile
>>> d = tempfile.mkdtemp()
>>> w = DatasetWriter(d + "/flights.parquet")
>>> w.write([error_row({"flight": 0, "environment": "e.yaml", "mission": "F a", "objective": "worst-case",
...                     "budget": None, "controller": "pid", "projector": "adversary", "noise": 0.0,
...                     "dropout": 0.0, "latency": 0.0, "gust": None, "seed": 0}, "boom", "w1")])
1
>>> sorted(finished_flights(d + "/flights.parquet")), read_rows(d + "/flights.parquet")["status"].tolist()
([0], ['error'])
"""

from __future__ import annotations

import math
import os
import uuid
from pathlib import Path

from quadlab.io.writing import atomic_path

__all__ = ["COLUMNS", "OPTIONAL_COLUMNS", "STATUSES", "DatasetWriter", "error_row", "finished_flights", "read_rows", "schema"]

_STR, _F64, _I64, _BOOL, _STRS = "string", "float64", "int64", "bool", "list<string>"
#: The columns of a flight's row, in order, with their types: the key, the
#: parameters (as in the campaign file), every field of ``quadlab simulate
#: --json``, then J*, the status, the error and the worker.
COLUMNS = (
    ("flight", _I64),
    ("environment", _STR), ("mission", _STR), ("objective", _STR), ("budget", _F64), ("controller", _STR),
    ("projector", _STR), ("noise", _F64), ("dropout", _F64), ("latency", _F64), ("gust", _STR), ("seed", _I64),
    ("regions", _STRS), ("observations", _STRS), ("accepted", _BOOL), ("success", _BOOL),
    ("planned_distance", _F64), ("flown_distance", _F64), ("max_tracking_error", _F64),
    ("min_obstacle_clearance", _F64), ("min_boundary_clearance", _F64), ("entered_other_regions", _STRS),
    ("sim_time", _F64), ("wall_time", _F64), ("failures", _STRS),
    ("worst_case_distance", _F64), ("status", _STR), ("error", _STR), ("worker", _STR),
)
#: Columns a part file has only when its rows carry them: the optional axes of the
#: campaign file (``fidelity``, ``sensing``) and the camera's figures.
OPTIONAL_COLUMNS = (("fidelity", _STR), ("sensing", _STR), ("camera_frames", _I64), ("misreads", _I64),
                    ("camera_startup_s", _F64))
#: ``status`` values: accepted with no failure, flown but failed, or the flight raised.
STATUSES = ("success", "failed", "error")


def schema(optional=()):
    """The pyarrow schema of :data:`COLUMNS` and the ``optional`` ones of
    :data:`OPTIONAL_COLUMNS` (every column nullable)."""
    import pyarrow as pa

    types = {_STR: pa.string(), _F64: pa.float64(), _I64: pa.int64(), _BOOL: pa.bool_(), _STRS: pa.list_(pa.string())}
    return pa.schema([(name, types[t]) for name, t in _columns(optional)])


def _columns(optional=()) -> tuple:
    return COLUMNS + tuple(c for c in OPTIONAL_COLUMNS if c[0] in optional)


def error_row(params: dict, message: str, worker: str | None = None, worst_case: float | None = None) -> dict:
    """The row of a flight that raised: its parameters, status ``error`` and the message."""
    row = {name: None for name, _ in COLUMNS}
    row.update({k: params[k] for k in params if k in row or k in dict(OPTIONAL_COLUMNS)})
    row.update(status="error", error=message, worker=worker, worst_case_distance=worst_case)
    return row


def _clean(row: dict, optional=()) -> dict:
    """JSON-style values for Arrow: non-finite floats become null (as in ``--json``)."""
    out = {}
    for name, t in _columns(optional):
        v = row.get(name)
        if t == _F64 and v is not None:
            v = float(v)
            v = v if math.isfinite(v) else None
        elif t == _STRS and v is not None:
            v = [str(x) for x in v]
        out[name] = v
    return out


class DatasetWriter:
    """Appends batches of rows to a Parquet dataset, one part file per batch, each
    written atomically; a flight already written is never written again."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.written: set[int] = set(finished_flights(self.path))

    def write(self, rows: list[dict]) -> int:
        """Write the rows not yet in the dataset as one part file; returns how many."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        fresh, seen = [], set()
        optional = tuple(name for name, _ in OPTIONAL_COLUMNS if any(name in r for r in rows))
        for r in rows:
            n = int(r["flight"])
            if n not in self.written and n not in seen:
                seen.add(n)
                fresh.append(_clean(r, optional))
        if not fresh:
            return 0
        fresh.sort(key=lambda r: r["flight"])
        table = pa.Table.from_pylist(fresh, schema=schema(optional))
        name = f"part-{fresh[0]['flight']:08d}-{uuid.uuid4().hex[:8]}.parquet"
        with atomic_path(self.path / name) as tmp:
            pq.write_table(table, tmp)
        self.written |= seen
        return len(fresh)


def _parts(path: Path) -> list[Path]:
    if not path.is_dir():
        return []
    return sorted(p for p in path.iterdir() if p.suffix == ".parquet" and not p.name.startswith((".", "_")))


def finished_flights(path: str | os.PathLike) -> set[int]:
    """The flight numbers already in the dataset (reading only that column)."""
    import pyarrow.parquet as pq

    done: set[int] = set()
    for part in _parts(Path(path)):
        done.update(pq.read_table(part, columns=["flight"]).column("flight").to_pylist())
    return done


def read_rows(path: str | os.PathLike):
    """The dataset as a pandas DataFrame sorted by ``flight``, each flight once
    (the first part file that holds it wins)."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = _parts(Path(path))
    if not parts:
        return schema().empty_table().to_pandas()
    optional = {name for p in parts for name in pq.read_schema(p).names if name in dict(OPTIONAL_COLUMNS)}
    table = pa.concat_tables([pq.read_table(p, schema=schema(optional)) for p in parts])
    df = table.to_pandas()
    df = df.drop_duplicates("flight", keep="first").sort_values("flight", kind="stable").reset_index(drop=True)
    return df if isinstance(df, pd.DataFrame) else pd.DataFrame(df)
