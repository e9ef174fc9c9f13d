"""Reading and writing the CSV tables of designs and results."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from demcal.config.base import check_readable_file
from demcal.errors import InputError
from demcal.jsonio import MAX_CSV_BYTES, check_size

#: Most columns, and bytes of the header line, of a CSV table: a design has one column
#: per factor (≤ 23 for a 24-run Plackett-Burman) plus a few bookkeeping ones.
MAX_CSV_COLUMNS = 10_000
MAX_CSV_HEADER_BYTES = 1_000_000


def read_csv(path: str | Path) -> pd.DataFrame:
    """Read a CSV table; a missing, empty or malformed file is an :class:`InputError`."""
    p = check_readable_file(path, "CSV file")
    check_size(p, MAX_CSV_BYTES, "CSV table")
    with p.open("rb") as fh:   # the header line, read in bounded pieces
        head = fh.readline(MAX_CSV_HEADER_BYTES + 1)
    if len(head) > MAX_CSV_HEADER_BYTES or head.count(b",") + 1 > MAX_CSV_COLUMNS:
        raise InputError(f"{p}: the header has more than {MAX_CSV_COLUMNS} columns or "
                         f"{MAX_CSV_HEADER_BYTES} bytes (the limit of a design or data table)")
    try:
        df = pd.read_csv(p, comment="#", skipinitialspace=True)
        # pandas renames a repeated column "x" to "x.1"; read the header as written to catch it
        header = pd.read_csv(p, comment="#", skipinitialspace=True, header=None, nrows=1).iloc[0]
    except pd.errors.EmptyDataError:
        raise InputError(f"{p}: empty file") from None
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{p}: not a readable CSV file ({(str(exc).splitlines() or [''])[0]})") from None
    if df.empty:
        raise InputError(f"{p}: no data rows")
    names = [str(c).strip() for c in header]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"{p}: column {dup[0]!r} appears more than once")
    df.columns = [str(c).strip() for c in df.columns]
    return df


def write_csv(df: pd.DataFrame, path: str | Path) -> None:
    """Write a table as CSV (no index), creating the parent folder."""
    p = Path(path)
    if p.parent and not p.parent.exists():
        p.parent.mkdir(parents=True)
    df.to_csv(p, index=False, float_format="%.10g")
