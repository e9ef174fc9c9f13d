"""Reading and writing the CSV tables of designs and results."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from demcal.errors import InputError


def read_csv(path: str | Path) -> pd.DataFrame:
    """Read a CSV table; a missing, empty or malformed file is an :class:`InputError`."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    try:
        df = pd.read_csv(p, comment="#", skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise InputError(f"{p}: empty file") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: not a readable CSV file ({str(exc).splitlines()[0]})") from None
    if df.empty:
        raise InputError(f"{p}: no data rows")
    df.columns = [str(c).strip() for c in df.columns]
    return df


def write_csv(df: pd.DataFrame, path: str | Path) -> None:
    """Write a table as CSV (no index), creating the parent folder."""
    p = Path(path)
    if p.parent and not p.parent.exists():
        p.parent.mkdir(parents=True)
    df.to_csv(p, index=False, float_format="%.10g")
