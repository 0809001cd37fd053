"""prsm's CSV files as pandas DataFrames, typed the same way every time."""

from __future__ import annotations

import os
from typing import Iterable

import pandas as pd

from . import _prsm

#: Identifier columns, kept as integers.
ID_COLUMNS = ("instance", "draw", "point")


def instances(path: "os.PathLike[str] | str") -> pd.DataFrame:
    """``instances.csv`` (or a file of its columns): the text columns (status, response,
    poincare) as str with "" for an empty field, identifiers as int64, every other column
    float64 (NaN where a run has no value)."""
    text = [c for c in _prsm.text_columns()]
    frame = pd.read_csv(path, dtype={c: str for c in text}, keep_default_na=True)
    return _typed(frame, text)


def table(path: "os.PathLike[str] | str") -> pd.DataFrame:
    """Any other table prsm writes (summary.csv, yield.csv, tolerance.csv, sensitivity.csv):
    text columns as str, booleans as bool, every number float64."""
    frame = pd.read_csv(path)
    text = [
        c
        for c in frame.columns
        if frame[c].dtype != bool
        and (pd.api.types.is_object_dtype(frame[c]) or pd.api.types.is_string_dtype(frame[c]))
    ]
    return _typed(frame, text)


def _typed(frame: pd.DataFrame, text: Iterable[str]) -> pd.DataFrame:
    text = set(text)
    for c in frame.columns:
        if c in text:
            frame[c] = frame[c].fillna("").astype(str)
        elif c in ID_COLUMNS:
            frame[c] = frame[c].astype("int64")
        elif frame[c].dtype == bool:
            continue
        else:
            frame[c] = pd.to_numeric(frame[c], errors="coerce").astype("float64")
    return frame
