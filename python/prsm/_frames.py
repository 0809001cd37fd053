"""prsm's CSV files as pandas DataFrames, typed the same way every time."""

from __future__ import annotations

import io
import os
from typing import Union

import pandas as pd

from . import _prsm

#: Identifier columns, kept as integers.
ID_COLUMNS = ("instance", "draw", "point")

#: A file by its path, or its bytes (a run held in memory).
Source = Union[str, "os.PathLike[str]", bytes]


def _open(src: Source):
    return io.BytesIO(src) if isinstance(src, bytes) else src


def _header(src: Source) -> list:
    if isinstance(src, bytes):
        line = src.split(b"\n", 1)[0].decode()
    else:
        with open(src, encoding="utf-8") as f:
            line = f.readline()
    return line.rstrip("\r\n").split(",")


def instances(src: Source) -> pd.DataFrame:
    """``instances.csv`` (or a file of its columns): the text columns (status, response,
    poincare) as str with "" for an empty field, identifiers as int64, every other column
    float64 (NaN where a run has no value). One typed read, no conversion after it."""
    text = set(_prsm.text_columns())
    dtype = {
        c: (str if c in text else "int64" if c in ID_COLUMNS else "float64") for c in _header(src)
    }
    frame = pd.read_csv(_open(src), dtype=dtype)
    for c in text.intersection(frame.columns):
        frame[c] = frame[c].fillna("")
    return frame


def table(src: Source) -> pd.DataFrame:
    """Any other table prsm writes (summary.csv, yield.csv, tolerance.csv, sensitivity.csv,
    probes.csv): text columns as str ("" where empty), booleans as bool, identifiers as int64,
    every other number float64."""
    frame = pd.read_csv(_open(src))
    for c in frame.columns:
        col = frame[c]
        if col.dtype == bool:
            continue
        if pd.api.types.is_object_dtype(col) or pd.api.types.is_string_dtype(col):
            frame[c] = col.fillna("").astype(str)
        elif c in ID_COLUMNS:
            frame[c] = col.astype("int64")
        elif col.dtype != "float64":
            frame[c] = col.astype("float64")
    return frame
