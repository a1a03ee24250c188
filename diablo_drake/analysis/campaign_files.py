"""The files of a Monte Carlo campaign (:mod:`diablo_drake.analysis.montecarlo`): the table
streamed row by row (:class:`RowStream`), read back strictly (:func:`read_records`), written
atomically (:func:`replace_atomically`), and owned by one campaign at a time
(:class:`CampaignLock`).

A campaign at ``--out FILE`` writes ``FILE.partial`` (the rows as they come), ``FILE``,
``FILE.summary.json`` and, while it runs, ``FILE.lock``: an exclusive ``fcntl`` lock held
for the whole campaign, the file naming the pid that holds it. A second campaign on the same
FILE finds the lock taken and stops before it touches anything (:class:`CampaignBusyError`).
The kernel drops the lock with its process, so a campaign killed with SIGKILL leaves a lock
file that the next campaign takes over.

Reading a table back for ``--resume`` trusts nothing in it: the file must be a regular file
of a bounded size, UTF-8 without NUL bytes, each record with one cell per column; a record
that breaks this is a :class:`~diablo_drake.yaml_io.ConfigError` naming its line. Only the
last record may be cut short (a writer killed in the middle of it, so no line end after it):
it is left out.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
from pathlib import Path

from diablo_drake.errors import InputError
from diablo_drake.yaml_io import ConfigError, open_regular, short

#: The bytes a row of the table may take when read back: its numbers take ~600, and the
#: error and safe-mode messages are cut to :data:`MAX_MESSAGE_CHARS` each.
MAX_ROW_BYTES = 16_000
MAX_MESSAGE_CHARS = 2_000
#: Rows of other seeds a table read back may hold besides the campaign's own.
SLACK_ROWS = 1_000
#: The most runs of one campaign: its rows are held in memory (about 5 kB each, 0.5 GB at
#: the bound) and its scheduler holds a task per run; split a larger one with first_seed.
MAX_RUNS = 100_000
#: The table's columns that are not numbers: True/False, and text (empty: None).
BOOL_COLUMNS = ("fell", "safe_mode_entered", "torques_finite", "success")
TEXT_COLUMNS = ("safe_mode_reason", "simulator_error", "error")


class CampaignBusyError(InputError):
    """Another campaign holds the lock of the same ``--out``."""


def replace_atomically(path: Path, write) -> None:
    """``write(tmp)`` to a temporary file next to ``path``, then renamed over it: ``path`` is
    the old file or the new one, never half of one."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


class RowStream:
    """The rows of a campaign appended to a CSV file as they come, each flushed at once (and
    written in one call: a signal cannot cut one in half). The file is first (re)written with
    the rows already done."""

    def __init__(self, path: Path, fieldnames: list[str], rows=()):
        self.path, self.fieldnames, self.rows = path, fieldnames, list(rows)

        def write(tmp):
            with tmp.open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=fieldnames)
                writer.writeheader()
                writer.writerows(self.rows)

        replace_atomically(path, write)
        self._file = path.open("a", newline="")

    def write(self, row: dict) -> None:
        buf = io.StringIO()
        csv.DictWriter(buf, fieldnames=self.fieldnames).writerow(row)
        self._file.write(buf.getvalue())
        self._file.flush()
        self.rows.append(row)

    def close(self) -> None:
        self._file.close()


def table_limit(runs: int) -> int:
    """The most bytes a table of ``runs`` rows (and :data:`SLACK_ROWS` more) can hold."""
    return MAX_ROW_BYTES * (runs + SLACK_ROWS + 1)


def read_records(path: Path, limit: int) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """The header and the records of the CSV file ``path``, each record with the line it
    starts on; ConfigError naming the line for what a campaign cannot have written. ``limit``:
    the most bytes the file may hold (checked before reading)."""
    with open_regular(path, limit, "more than a table of this campaign holds") as f:
        raw = f.read(limit + 1)
    if len(raw) > limit:
        raise ConfigError(f"{path}: grew past {limit // 1000} kB while read")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw[:err.start].count(b"\n") + 1
        raise ConfigError(f"{path} line {line}: not UTF-8 text (a campaign writes none)") \
            from None
    if "\0" in text:
        line = text[:text.index("\0")].count("\n") + 1
        raise ConfigError(f"{path} line {line}: a NUL byte (a campaign writes none)")
    reader = csv.reader(io.StringIO(text, newline=""))
    records, line = [], 1
    header = None
    try:
        for record in reader:
            if header is None:
                header = record
            elif record:
                records.append((line, record))
            line = reader.line_num + 1
    except csv.Error as err:
        raise ConfigError(f"{path} line {reader.line_num}: not CSV ({err})") from None
    if header is None:
        raise ConfigError(f"{path}: empty; a campaign's table has a header line")
    if records and not text.endswith("\n"):  # a writer killed in the middle of its row
        records.pop()
    for where, record in records:
        if len(record) != len(header):
            raise ConfigError(f"{path} line {where}: {len(record)} cells, the table has "
                              f"{len(header)} columns ({short(','.join(record))})")
    return header, records


def _typed(key: str, text: str):
    """A CSV cell back to the value the campaign's run gave it; ValueError if its column
    cannot hold it."""
    if text == "":
        return None
    if key in TEXT_COLUMNS:
        return text
    if key in BOOL_COLUMNS:
        if text not in ("True", "False"):
            raise ValueError("expected True or False")
        return text == "True"
    if key == "seed":
        if not (text.isascii() and text.isdigit()) or int(text) >= 2**32:
            raise ValueError("expected a seed, a whole number in [0, 2**32)")
        return int(text)
    try:
        return float(text)
    except ValueError:
        raise ValueError("expected a number") from None


def read_rows(path: Path, runs: int = MAX_RUNS) -> tuple[list[str], list[dict]]:
    """The columns and the rows of a campaign's table (CSV, a ``.partial`` too, or Parquet),
    the values typed as :func:`~diablo_drake.analysis.montecarlo.run_one` returns them. A
    row cut short (a writer killed in the middle of it) is left out; anything else a
    campaign cannot have written (a cell its column cannot hold, NUL bytes, binary, a file
    larger than ``runs`` rows take) is a ConfigError naming the line."""
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        with open_regular(path, table_limit(runs), "more than a table of this campaign holds"):
            pass
        try:
            table = pq.read_table(path)
        except Exception as err:  # pyarrow's own kinds: not Parquet, cut short
            raise ConfigError(f"{path}: not a Parquet table ({err})") from None
        return list(table.column_names), table.to_pylist()
    fieldnames, records = read_records(path, table_limit(runs))
    rows = []
    for line, record in records:
        row = {}
        for key, text in zip(fieldnames, record, strict=True):
            try:
                row[key] = _typed(key, text)
            except ValueError as err:
                raise ConfigError(f"{path} line {line}: {key}={short(text)}: {err}") from None
        rows.append(row)
    return fieldnames, rows


class CampaignLock:
    """The exclusive lock of the campaign at ``out`` (``FILE.lock``, naming its pid), held
    from ``__enter__`` to ``__exit__``; raises :class:`CampaignBusyError` naming the pid of
    the campaign that holds it."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.path = self.out.with_name(self.out.name + ".lock")
        self._fd = None

    def __enter__(self) -> CampaignLock:
        import fcntl

        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 100).decode(errors="replace").strip() or "unknown"
                os.close(fd)
                raise CampaignBusyError(
                    f"--out={self.out}: another campaign (pid {holder}) is running on it "
                    f"(it holds {self.path}); wait for it to end, or give another --out"
                ) from None
            # a campaign ending unlinks the file it locked: ours must still be the one there
            with contextlib.suppress(FileNotFoundError):
                if os.fstat(fd).st_ino == os.stat(self.path).st_ino:
                    break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            self.path.unlink(missing_ok=True)  # still held: nobody can take it in between
            os.close(self._fd)
            self._fd = None
