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
import re
import stat
import uuid
from pathlib import Path

from quadlab.errors import DatasetError
from quadlab.io.writing import atomic_path

__all__ = ["COLUMNS", "OPTIONAL_COLUMNS", "STATUSES", "DatasetError", "DatasetWriter", "error_row", "finished_flights",
           "read_rows", "schema"]

_STR, _F64, _I64, _BOOL, _STRS, _F64S = "string", "float64", "int64", "bool", "list<string>", "list<double>"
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
#: campaign file (``fidelity``, ``sensing``, ``team``, ``cycles``), the camera's
#: figures, a team's (:mod:`quadlab.campaign.rows`; ``worst_case_makespan`` for
#: the makespan cost) and a persistent flight's (its flown ``gaps`` and the
#: synthesis' ``worst_case_gap``, metres).
OPTIONAL_COLUMNS = (("fidelity", _STR), ("sensing", _STR), ("camera_frames", _I64), ("misreads", _I64),
                    ("camera_startup_s", _F64), ("team", _STR), ("vehicles", _I64), ("min_vehicle_separation", _F64),
                    ("makespan_s", _F64), ("vehicle_flown_distance", _F64S), ("vehicle_regions", _STRS),
                    ("worst_case_makespan", _F64), ("cycles", _I64), ("gaps", _F64S), ("worst_case_gap", _F64))
#: ``status`` values: accepted with no failure, flown but failed, or the flight raised.
STATUSES = ("success", "failed", "error")


def schema(optional=()):
    """The pyarrow schema of :data:`COLUMNS` and the ``optional`` ones of
    :data:`OPTIONAL_COLUMNS` (every column nullable)."""
    import pyarrow as pa

    types = {_STR: pa.string(), _F64: pa.float64(), _I64: pa.int64(), _BOOL: pa.bool_(), _STRS: pa.list_(pa.string()),
             _F64S: pa.list_(pa.float64())}
    return pa.schema([(name, types[t]) for name, t in _columns(optional)])


def _columns(optional=()) -> tuple:
    return COLUMNS + tuple(c for c in OPTIONAL_COLUMNS if c[0] in optional)


def error_row(params: dict, message: str, worker: str | None = None, worst_case: float | None = None,
              **optional) -> dict:
    """The row of a flight that raised: its parameters, status ``error`` and the
    message (and the ``optional`` columns given, e.g. ``worst_case_gap``)."""
    row = {name: None for name, _ in COLUMNS}
    row.update({k: params[k] for k in params if k in row or k in dict(OPTIONAL_COLUMNS)})
    row.update(status="error", error=message, worker=worker, worst_case_distance=worst_case, **optional)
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
        elif t == _F64S and v is not None:
            v = [float(x) if x is not None and math.isfinite(float(x)) else None for x in v]
        out[name] = v
    return out


class DatasetWriter:
    """Appends batches of rows to a Parquet dataset, one part file per batch, each
    written atomically; a flight already written is never written again."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if self.path.is_symlink():  # a planted link would send the parts to its target
            raise DatasetError(f"{self.path}: is a symlink, not the dataset's folder; refusing to write through it")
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


#: The name of a part file quadlab writes: the first flight, a random tag.
PART_NAME = re.compile(r"part-\d{8,}-[0-9a-f]{8}\.parquet\Z")


def _parts(path: Path) -> list[Path]:
    """The part files of the dataset, each checked before it is opened: a
    regular file (not a symlink, FIFO or device) named as quadlab names them.
    Hidden files (a part being written) are skipped; anything else is refused."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return []
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if not stat.S_ISDIR(mode):
        raise DatasetError(f"{path}: not a folder of part files (a symlink, a file or a device); "
                           "not a dataset quadlab wrote")
    parts = []
    for p in sorted(path.iterdir()):
        if p.name.startswith("."):
            continue
        st = os.lstat(p).st_mode
        if not stat.S_ISREG(st):
            raise DatasetError(f"{p}: not a regular file (a symlink, a folder, a FIFO or a device); "
                               "remove it from the dataset")
        if not PART_NAME.match(p.name):
            raise DatasetError(f"{p}: not a part file quadlab writes (part-NNNNNNNN-XXXXXXXX.parquet); "
                               "remove it from the dataset")
        parts.append(p)
    return parts


def _part_schema(part: Path):
    """The Arrow schema of one part, or a DatasetError naming it (not Parquet)."""
    import pyarrow.parquet as pq

    try:
        return pq.read_schema(part)
    except Exception as exc:  # pyarrow raises several types for a file that is not Parquet
        raise DatasetError(f"{part}: not a Parquet file ({type(exc).__name__}); remove it from the dataset") from None


def _read_part(part: Path, columns=None, optional=()):
    """One part as an Arrow table with :func:`schema`'s columns and types (and
    the ``optional`` ones, null where the part has none), or a DatasetError
    naming it (not Parquet, another schema, ``flight`` not int64)."""
    import pyarrow.parquet as pq

    found = _part_schema(part)
    want = schema()
    names = set(found.names)
    missing = [f.name for f in want if f.name not in names]
    wrong = [f.name for f in want if f.name in names and found.field(f.name).type != f.type]
    if missing or wrong:
        detail = f"no column {', '.join(missing[:3])}" if missing else f"column {', '.join(wrong[:3])} of another type"
        raise DatasetError(f"{part}: {detail}; not a part of a quadlab campaign dataset")
    try:
        return pq.read_table(part, columns=columns, schema=schema(optional) if columns is None else None)
    except Exception as exc:
        raise DatasetError(f"{part}: unreadable Parquet ({type(exc).__name__}); remove it from the dataset") from None


def finished_flights(path: str | os.PathLike) -> set[int]:
    """The flight numbers already in the dataset (reading only that column)."""
    done: set[int] = set()
    for part in _parts(Path(path)):
        done.update(_read_part(part, columns=["flight"]).column("flight").to_pylist())
    return done


def read_rows(path: str | os.PathLike):
    """The dataset as a pandas DataFrame sorted by ``flight``, each flight once
    (the first part file that holds it wins)."""
    import pandas as pd
    import pyarrow as pa

    parts = _parts(Path(path))
    if not parts:
        return schema().empty_table().to_pandas()
    optional = {name for p in parts for name in _part_schema(p).names if name in dict(OPTIONAL_COLUMNS)}
    table = pa.concat_tables([_read_part(p, optional=optional) for p in parts])
    df = table.to_pandas()
    df = df.drop_duplicates("flight", keep="first").sort_values("flight", kind="stable").reset_index(drop=True)
    return df if isinstance(df, pd.DataFrame) else pd.DataFrame(df)
