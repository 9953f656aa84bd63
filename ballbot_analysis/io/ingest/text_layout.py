"""Text logs of any layout: a header line or none, a wrong header replaced, rows with
extra values, several files of one run joined on a column.

The profile's ``[source]`` says which (``columns``, ``header``, ``extra_values``,
``files``); nothing is guessed: a first line of numbers is never taken for a header,
and a row of the wrong length is an error naming its line.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ...errors import ConfigError, FormatError, InputError
from ...profiles.schema import LogSource, SourceFile
from ..provenance.hashing import sha256_path

SEPARATORS = {",": ",", ";": ";", "tab": "\t"}


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _lines(path: Path, comment: str, drop_last: bool) -> list[tuple[int, str]]:
    """(line number from 1, text) of the lines that hold something, comments removed."""
    try:
        text = path.read_text(encoding="utf-8-sig")  # a spreadsheet's byte-order mark
    except UnicodeDecodeError as err:
        raise FormatError(f"{path}: not a readable text log (not UTF-8 text: {err})") from err
    rows = text.splitlines()
    if drop_last and rows:
        rows = rows[:-1]
    out = []
    for i, line in enumerate(rows, 1):
        if comment:
            line = line.split(comment, 1)[0]
        if line.strip():
            out.append((i, line))
    return out


def _split(line: str, delimiter: str) -> list[str]:
    """One line's values; a delimited line may quote its values ("t_now","Tx")."""
    if delimiter == "whitespace":
        return line.split()
    sep = SEPARATORS[delimiter]
    if '"' not in line:
        return [c.strip() for c in line.split(sep)]
    return [c.strip() for c in next(csv.reader([line], delimiter=sep))]


def _unique(names: list[str]) -> list[str]:
    """Names made unique the way spreadsheets do (a repeated ``x`` becomes ``x.1``)."""
    seen: dict[str, int] = {}
    out = []
    for n in names:
        k = seen.get(n, 0)
        out.append(n if k == 0 else f"{n}.{k}")
        seen[n] = k + 1
    return out


def read_table(path: Path, delimiter: str, comment: str, header: str,
               columns: Sequence[str] | None, extra_values: str, where: str,
               drop_last: bool = False) -> pd.DataFrame:
    """One text file as a table of its columns (numbers where every cell is one, text
    otherwise; an empty cell is NaN). ``where`` names the profile's keys in errors."""
    lines = _lines(path, comment, drop_last)
    if not lines:
        raise InputError(f"{path}: the text log has no rows")
    first_no, first = lines[0]
    tokens = _split(first, delimiter)
    if header == "first-line":
        if tokens and all(_is_number(x) for x in tokens):
            raise InputError(
                f"{path}: line {first_no} is numbers ({' '.join(tokens[:4])}"
                f"{' ...' if len(tokens) > 4 else ''}), not a header naming the columns; "
                f"name them in {where}: source.columns = [...] ({len(tokens)} names, in "
                "order) and header = \"none\"")
        names = _unique(tokens)
        body = lines[1:]
    else:
        names = list(columns or [])
        body = lines[1:] if header == "replace" else lines
        if header == "none" and len(lines) > 1 and not all(map(_is_number, tokens)) and all(
                map(_is_number, _split(lines[1][1], delimiter))):
            raise InputError(f"{path}: line {first_no} is not numbers ({' '.join(tokens[:4])}"
                             f"{' ...' if len(tokens) > 4 else ''}) while the next is: a "
                             f"header? set source.header = \"replace\" in {where} to skip "
                             "it (source.columns names the columns)")
    if not body:
        raise InputError(f"{path}: the text log has a header but no rows")
    n = len(names)
    text: list[str] = []
    sep_char = SEPARATORS.get(delimiter)
    for no, line in body:
        if sep_char is not None and '"' not in line and line.count(sep_char) == n - 1:
            text.append(line)  # the common case, counted without splitting
            continue
        row = _split(line, delimiter)
        if len(row) != n:
            if len(row) > n and extra_values == "ignore":
                line = SEPARATORS.get(delimiter, " ").join(
                    f'"{c}"' if '"' not in c and (SEPARATORS.get(delimiter, " ") in c)
                    else c for c in row[:n])
            else:
                named = "source.columns" if header != "first-line" else "the header line"
                hint = (f"; set source.extra_values = \"ignore\" in {where} to keep the "
                        f"first {n}" if len(row) > n else "")
                if no == first_no and header == "none" and not all(map(_is_number, row)):
                    hint = (f"; the line is not numbers: a header? set source.header = "
                            f"\"replace\" in {where} to skip it")
                raise InputError(f"{path}: line {no} has {len(row)} values, expected {n} "
                                 f"(the names of {named}){hint}")
        text.append(line)
    # every row checked: pandas' C parser reads the values (numbers where a column is all
    # numbers, text otherwise, an empty cell NaN)
    sep = r"\s+" if delimiter == "whitespace" else SEPARATORS[delimiter]
    try:
        frame = pd.read_csv(io.StringIO("\n".join(text)), sep=sep, header=None,
                            names=list(range(n)), engine="c", skip_blank_lines=False)
    except (pd.errors.ParserError, ValueError) as err:
        raise FormatError(f"{path}: not a readable text log ({err})") from err
    frame.columns = names
    empty = frame.isna().all(axis=1).to_numpy()
    if empty.any():
        raise InputError(f"{path}: line {body[int(np.argmax(empty))][0]} is empty (every cell "
                         "missing)")
    return frame


def _value(v: Any) -> str:
    """A cell as the file has it (``1.0``, ``'a'``), not numpy's ``np.float64(1.0)``."""
    return repr(v.item() if hasattr(v, "item") else v)


def companion_path(path: Path, source: LogSource, f: SourceFile, where: str) -> Path:
    """The file of ``f`` beside the main file ``path``: its name with the main suffix
    (``source.suffix``, default the extension) replaced by ``f.suffix``."""
    main = source.suffix if source.suffix is not None else path.suffix
    if not main or not path.name.endswith(main):
        raise ConfigError(f"{where}: key 'source.suffix': the main file {path.name} does not "
                          f"end with {main!r}; set source.suffix to the end of its name that "
                          "the other files' suffixes replace")
    return path.with_name(path.name[: len(path.name) - len(main)] + f.suffix)


def join_files(path: Path, table: pd.DataFrame, source: LogSource, where: str
               ) -> tuple[pd.DataFrame, list[dict[str, Any]]]:
    """The main file's ``table`` with the columns of every ``source.files`` entry joined
    on, row for row by the entry's join column; the files read, with their sha256."""
    read: list[dict[str, Any]] = []
    for i, f in enumerate(source.files):
        key = f"{where}: key 'source.files[{i}]'"
        other = companion_path(path, source, f, where)
        if not other.is_file():
            raise InputError(f"{other}: no such file, which {key} (suffix {f.suffix!r}) joins "
                             f"to {path.name}")
        extra = read_table(other, source.delimiter, source.comment, f.header_mode, f.columns,
                           f.extra_values, where)
        for name, frame in ((path, table), (other, extra)):
            if f.join not in frame.columns:
                raise InputError(f"{name}: no column '{f.join}' to join on ({key}.join); "
                                 f"columns: {', '.join(map(str, frame.columns))}")
        a, b = table[f.join], extra[f.join]
        for name, v in ((path, a), (other, b)):
            dup = v[v.duplicated()]
            if len(dup):
                raise InputError(f"{name}: column '{f.join}' repeats the value "
                                 f"{_value(dup.iloc[0])} (a join column must name each row "
                                 "once)")
        only_a, only_b = a[~a.isin(b)], b[~b.isin(a)]
        if len(only_a) or len(only_b):
            raise InputError(
                f"{path} and {other}: their rows disagree on '{f.join}': {len(only_a)} rows "
                f"of the first have no partner in the second"
                + (f" (first: {_value(only_a.iloc[0])})" if len(only_a) else "")
                + f", {len(only_b)} of the second none in the first"
                + (f" (first: {_value(only_b.iloc[0])})" if len(only_b) else ""))
        clash = sorted((set(extra.columns) & set(table.columns)) - {f.join})
        if clash:
            raise InputError(f"{other}: columns {', '.join(map(str, clash))} are in {path.name} "
                             f"too; rename them ({key}.columns)")
        table = table.merge(extra, on=f.join, how="left", sort=False)
        read.append({"path": str(other),
                     "sha256": sha256_path(other)})
    return table, read
