"""Typed reading of TOML tables with one error format, shared by catalogs and task files.

A :class:`Table` wraps one TOML table and knows where it came from (file, entry), so every
accessor can raise an error naming the file, the entry, the key and what is allowed. Unknown
keys are errors too: a misspelt key silently ignored is the worst kind of bug in a data file.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any, Callable, Iterable, TypeVar

from ._errors import CatalogError

E = TypeVar("E", bound=Exception)
_T = TypeVar("_T")


def load_toml(path: Path, error: Callable[[str, str, str, str], Exception] = CatalogError) -> dict:
    """Read a TOML file; a missing file or a syntax error becomes ``error`` (file, '', '', why)."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise error(str(path), "", "", "no such file") from None
    except IsADirectoryError:
        raise error(str(path), "", "", "is a directory, expected a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(str(path), "", "", f"malformed TOML: {exc}") from None
    except UnicodeDecodeError:
        raise error(str(path), "", "", "is not UTF-8 text") from None


class Table:
    """One TOML table with its location, for validated access.

    Args:
        data: the table.
        path: the file it was read from.
        entry: a human name for the table (``"modules[am]"``, ``"base"``).
        error: the exception class to raise, called as ``error(path, entry, key, message)``.
    """

    def __init__(
        self,
        data: Any,
        path: str,
        entry: str,
        error: Callable[[str, str, str, str], Exception] = CatalogError,
    ) -> None:
        self.path, self.entry, self.error = str(path), entry, error
        if not isinstance(data, dict):
            raise error(self.path, "", entry, f"must be a table, got {_kind(data)}")
        self.data = data

    def fail(self, key: str, message: str) -> Exception:
        """The error to raise for ``key`` of this table."""
        return self.error(self.path, self.entry, key, message)

    def has(self, key: str) -> bool:
        return key in self.data

    def allow_only(self, keys: Iterable[str]) -> None:
        """Reject keys outside ``keys``, listing the allowed ones."""
        allowed = list(keys)
        for key in self.data:
            if key not in allowed:
                raise self.fail(key, f"unknown key; allowed keys are {', '.join(allowed)}")

    def require(self, key: str) -> Any:
        if key not in self.data:
            raise self.fail(key, "is required")
        return self.data[key]

    def string(self, key: str, default: str | None = None) -> str:
        value = self.data.get(key, default) if default is not None else self.require(key)
        if not isinstance(value, str) or not value:
            raise self.fail(key, f"must be a non-empty string, got {value!r}")
        return value

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        low: float | None = None,
        low_open: bool = False,
    ) -> float:
        """A finite number; ``low`` bounds it from below (strictly when ``low_open``)."""
        value = self.data.get(key, default) if default is not None else self.require(key)
        return self.check_number(key, value, low=low, low_open=low_open)

    def check_number(
        self, key: str, value: Any, *, low: float | None = None, low_open: bool = False
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(key, f"must be a number, got {_kind(value)} {value!r}")
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value!r}")
        if low is not None and (value <= low if low_open else value < low):
            rule = ">" if low_open else ">="
            raise self.fail(key, f"must be {rule} {low:g}, got {value!r}")
        return float(value)

    def integer(self, key: str, default: int | None = None, *, low: int | None = None) -> int:
        value = self.data.get(key, default) if default is not None else self.require(key)
        return self.check_integer(key, value, low=low)

    def check_integer(self, key: str, value: Any, *, low: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be a whole number, got {_kind(value)} {value!r}")
        if low is not None and value < low:
            raise self.fail(key, f"must be >= {low}, got {value}")
        return value

    def vector(self, key: str, default: tuple[float, ...] | None = None, n: int = 3) -> tuple[float, ...]:
        value = self.data.get(key, default) if default is not None else self.require(key)
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.fail(key, f"must be a list of {n} numbers, got {value!r}")
        return tuple(self.check_number(key, v) for v in value)

    def range(self, key: str, default: tuple[float, float] | None = None) -> tuple[float, float]:
        """A ``[low, high]`` pair with low <= high."""
        low, high = self.vector(key, default, n=2)
        if low > high:
            raise self.fail(key, f"low <= high must hold, got low={low:g}, high={high:g}")
        return low, high

    def table(self, key: str, entry: str | None = None, default: dict | None = None) -> "Table":
        value = self.data.get(key, default) if default is not None else self.require(key)
        name = entry or (f"{self.entry}.{key}" if self.entry else key)
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a table, got {_kind(value)}")
        return Table(value, self.path, name, self.error)

    def tables(self, key: str, id_key: str = "id") -> list["Table"]:
        """An array of tables, each named ``key[<id>]`` (or ``key[<index>]`` without an id)."""
        value = self.data.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.fail(key, f"must be an array of tables ([[{key}]]), got {_kind(value)}")
        out = []
        for index, item in enumerate(value):
            ident = item.get(id_key)
            name = f"{key}[{ident}]" if isinstance(ident, str) else f"{key}[{index}]"
            out.append(Table(item, self.path, name, self.error))
        return out

    def choice(self, key: str, choices: Iterable[str], default: str | None = None) -> str:
        options = list(choices)
        value = self.data.get(key, default) if default is not None else self.require(key)
        if value not in options:
            raise self.fail(key, f"must be one of {', '.join(options)}, got {value!r}")
        return value


#: Characters that join names into ids (``<entry>/<mount>/<placement>``, ``<attachment>@<mount>``):
#: a name holding one would make two different things look alike.
SEPARATORS = ("/", "@")


def check_name(t: Table, key: str, name: str) -> str:
    """``name`` unless it is empty or holds a separator (:data:`SEPARATORS`)."""
    if not name or any(sep in name for sep in SEPARATORS):
        raise t.fail(key, f"must be a non-empty name without {' or '.join(repr(s) for s in SEPARATORS)}, got {name!r}")
    return name


def unique_ids(tables: list[Table], what: str) -> None:
    """Reject two entries of one kind with the same id, and ids holding a separator."""
    seen: set[str] = set()
    for t in tables:
        ident = check_name(t, "id", t.string("id"))
        if ident in seen:
            raise t.fail("id", f"duplicate {what} id {ident!r}; ids must be unique")
        seen.add(ident)


def _kind(value: Any) -> str:
    return {dict: "a table", list: "a list", str: "a string", bool: "a boolean"}.get(
        type(value), type(value).__name__
    )
