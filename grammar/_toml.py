"""Typed reading of TOML tables with one error format, shared by catalogs and task files.

A :class:`Table` wraps one TOML table and knows where it came from (file, entry), so every
accessor can raise an error naming the file, the entry, the key and what is allowed. Unknown
keys are errors too: a misspelt key silently ignored is the worst kind of bug in a data file.
"""

from __future__ import annotations

import json
import math
import tomllib
import unicodedata
from pathlib import Path
from typing import Any, Callable, Iterable, TypeVar

from ._errors import CatalogError
from ._limits import MAX_FILE_BYTES, MAX_LENGTH, MAX_MASS, MAX_NAME, MAX_PATH, MAX_PATH_PART, MAX_TEXT, MAX_DEGREES, MAX_ENTRIES

E = TypeVar("E", bound=Exception)
_T = TypeVar("_T")


def load_toml(path: Path, error: Callable[[str, str, str, str], Exception] = CatalogError) -> dict:
    """Read a TOML file; a missing file, one too large or a syntax error becomes ``error`` (file, '', '', why)."""
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise error(str(path), "", "", "no such file") from None
    except IsADirectoryError:
        raise error(str(path), "", "", "is a directory, expected a TOML file") from None
    except OSError as exc:
        raise error(str(path), "", "", f"cannot be read ({exc.strerror or exc})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise error(str(path), "", "", f"is larger than {MAX_FILE_BYTES} bytes, the most a task or catalog file may be")
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise error(str(path), "", "", f"malformed TOML: {exc}") from None
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise error(str(path), "", "", "malformed TOML: arrays or inline tables nested too deeply") from None
    except UnicodeDecodeError:
        raise error(str(path), "", "", "is not UTF-8 text") from None


class Table:
    """One TOML table with its location, for validated access.

    Every accessor checks one kind of value against its bounds (:mod:`grammar._limits`): names,
    free text, paths, whole numbers, lengths, masses, angles, directions. A task and a catalog
    read their values through these, so each rule is written once.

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
                raise self.fail(_show(key, 40, quote=False), f"unknown key; allowed keys are {', '.join(allowed)}")

    def require(self, key: str) -> Any:
        if key not in self.data:
            raise self.fail(key, "is required")
        return self.data[key]

    def _get(self, key: str, default: Any) -> Any:
        return self.data.get(key, default) if default is not None else self.require(key)

    def string(self, key: str, default: str | None = None) -> str:
        """A non-empty string of at most :data:`MAX_NAME` characters (for names, use :meth:`name`)."""
        value = self._get(key, default)
        if not isinstance(value, str) or not value or len(value) > MAX_NAME:
            raise self.fail(key, f"must be a string of 1 to {MAX_NAME} characters, got {_kind(value)} {_show(value)}")
        return value

    def name(self, key: str, default: str | None = None) -> str:
        """A name: 1 to :data:`MAX_NAME` printable characters, no path separator or join character
        (:data:`SEPARATORS`, ``\\``); names become folder, file and URDF link names."""
        return check_name(self, key, self._get(key, default))

    def text(self, key: str) -> str:
        """Optional free text (a description) of at most :data:`MAX_TEXT` characters; '' when absent."""
        value = self.data.get(key, "")
        if not isinstance(value, str) or len(value) > MAX_TEXT:
            raise self.fail(key, f"must be a string of at most {MAX_TEXT} characters, got {_kind(value)} {_show(value)}")
        return value

    def file_path(self, key: str) -> str:
        """A file name or path: at most :data:`MAX_PATH` characters, each part at most
        :data:`MAX_PATH_PART`, no control characters."""
        value = self.require(key)
        if not isinstance(value, str) or not value or len(value) > MAX_PATH \
                or any(len(part) > MAX_PATH_PART for part in value.split("/")) or _control(value):
            raise self.fail(key, f"must be a file path of 1 to {MAX_PATH} characters (at most {MAX_PATH_PART} between "
                                 f"slashes, no control characters), got {_kind(value)} {_show(value)}")
        return value

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        low: float | None = None,
        low_open: bool = False,
        high: float | None = None,
    ) -> float:
        """A finite number; ``low`` bounds it from below (strictly when ``low_open``), ``high`` from above."""
        return self.check_number(key, self._get(key, default), low=low, low_open=low_open, high=high)

    def check_number(
        self, key: str, value: Any, *, low: float | None = None, low_open: bool = False, high: float | None = None
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(key, f"must be a number, got {_kind(value)} {_show(value)}")
        if (isinstance(value, int) and abs(value) > 2**1023) or not math.isfinite(value):  # beyond float range
            raise self.fail(key, f"must be finite, got {_show(value)}")
        if (low is not None and (value <= low if low_open else value < low)) or (high is not None and value > high):
            lower = "" if low is None else f"{'>' if low_open else '>='} {low:g}"
            upper = "" if high is None else f"<= {high:g}"
            raise self.fail(key, f"must be {' and '.join(r for r in (lower, upper) if r)}, got {_show(value)}")
        return float(value)

    def length(self, key: str, default: float | None = None, *, low: float | None = -MAX_LENGTH,
               low_open: bool = False) -> float:
        """A length or coordinate [m] within :data:`MAX_LENGTH` (``low`` may raise the lower bound)."""
        return self.number(key, default, low=low, low_open=low_open, high=MAX_LENGTH)

    def mass(self, key: str, default: float | None = None, *, low_open: bool = True) -> float:
        """A mass [kg]: > 0 (>= 0 unless ``low_open``) and at most :data:`MAX_MASS`."""
        return self.number(key, default, low=0.0, low_open=low_open, high=MAX_MASS)

    def integer(self, key: str, default: int | None = None, *, low: int | None = None, high: int | None = None) -> int:
        return self.check_integer(key, self._get(key, default), low=low, high=high)

    def check_integer(self, key: str, value: Any, *, low: int | None = None, high: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be a whole number, got {_kind(value)} {_show(value)}")
        if (low is not None and value < low) or (high is not None and value > high):
            rule = " and ".join(r for r in ("" if low is None else f">= {low}", "" if high is None else f"<= {high}") if r)
            raise self.fail(key, f"must be {rule}, got {_show(value)}")
        return value

    def vector(self, key: str, default: tuple[float, ...] | None = None, n: int = 3,
               limit: float | None = None) -> tuple[float, ...]:
        """``n`` finite numbers, each of magnitude at most ``limit`` when given."""
        value = self._get(key, default)
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.fail(key, f"must be a list of {n} numbers, got {_kind(value)} {_show(value)}")
        low = None if limit is None else -limit
        return tuple(self.check_number(key, v, low=low, high=limit) for v in value)

    def position(self, key: str, default: tuple[float, ...] | None = None, n: int = 3) -> tuple[float, ...]:
        """A position, offset or size [m]: ``n`` numbers within +-:data:`MAX_LENGTH`."""
        return self.vector(key, default, n, limit=MAX_LENGTH)

    def angles_deg(self, key: str, default: tuple[float, ...] | None = None) -> tuple[float, ...]:
        """Three angles [deg] within +-:data:`MAX_DEGREES`."""
        return self.vector(key, default, limit=MAX_DEGREES)

    def direction(self, key: str) -> tuple[float, float, float]:
        """A unit vector from any non-zero 3-vector; the norm is taken after scaling by the largest
        entry, so 1e308 or 1e-300 entries neither overflow nor vanish."""
        v = self.vector(key)
        largest = max(abs(c) for c in v)
        if largest == 0.0:
            raise self.fail(key, f"must be a non-zero direction, got {list(v)}")
        scaled = [c / largest for c in v]
        norm = math.sqrt(sum(c * c for c in scaled))
        return tuple(c / norm for c in scaled)  # type: ignore[return-value]

    def range(self, key: str, default: tuple[float, float] | None = None) -> tuple[float, float]:
        """A ``[low, high]`` pair of coordinates [m] with low <= high."""
        low, high = self.position(key, default, n=2)
        if low > high:
            raise self.fail(key, f"low <= high must hold, got low={low:g}, high={high:g}")
        return low, high

    def table(self, key: str, entry: str | None = None, default: dict | None = None) -> "Table":
        value = self._get(key, default)
        name = entry or (f"{self.entry}.{key}" if self.entry else key)
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a table, got {_kind(value)}")
        return Table(value, self.path, name, self.error)

    def tables(self, key: str, id_key: str = "id", most: int = MAX_ENTRIES, why: str = "") -> list["Table"]:
        """An array of at most ``most`` tables, each named ``key[<id>]`` (or ``key[<index>]``)."""
        value = self.data.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.fail(key, f"must be an array of tables ([[{key}]]), got {_kind(value)}")
        if len(value) > most:
            raise self.fail(key, f"at most {most} [[{key}]] entries{why}, got {len(value)}")
        out = []
        where = f"{self.entry}.{key}" if self.entry else key
        for index, item in enumerate(value):
            ident = item.get(id_key)
            name = f"{where}[{_show(ident, 40, quote=False)}]" if isinstance(ident, str) else f"{where}[{index}]"
            out.append(Table(item, self.path, name, self.error))
        return out

    def choice(self, key: str, choices: Iterable[str], default: str | None = None) -> str:
        options = list(choices)
        value = self._get(key, default)
        if not isinstance(value, str) or value not in options:
            raise self.fail(key, f"must be one of {', '.join(options)}, got {_show(value)}")
        return value


def toml_text(data: dict[str, Any]) -> str:
    """TOML text that :func:`tomllib.loads` reads back as ``data`` (tables of strings, booleans,
    whole numbers, finite floats, lists and tables): one ``key = value`` line per top-level key,
    nested tables inline. For writing a catalog built in code next to a run's results."""

    def key(k: str) -> str:
        return k if k and all(c.isascii() and (c.isalnum() or c in "-_") for c in k) else value(k)

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v) if isinstance(v, int) or math.isfinite(v) else {True: "inf", False: "-inf"}.get(v > 0, "nan")
        if isinstance(v, str):
            # A JSON string is a TOML basic string, but for DEL, which TOML wants escaped too.
            return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + "}"
        raise TypeError(f"cannot write {type(v).__name__} as TOML")

    return "".join(f"{key(k)} = {value(v)}\n" for k, v in data.items())


#: Characters that join names into ids (``<entry>/<mount>/<placement>``, ``<attachment>@<mount>``):
#: a name holding one would make two different things look alike.
SEPARATORS = ("/", "@")


def check_name(t: Table, key: str, name: Any) -> str:
    """``name`` if it is a string of 1 to :data:`MAX_NAME` characters without control characters,
    path separators (``/``, ``\\``) or join characters (:data:`SEPARATORS`)."""
    if not isinstance(name, str) or not name or len(name) > MAX_NAME or _control(name) \
            or any(sep in name for sep in SEPARATORS + ("\\",)):
        raise t.fail(key, f"must be a name of 1 to {MAX_NAME} characters without '/' or '@' (nor '\\' or control "
                          f"characters), got {_kind(name)} {_show(name)}")
    return name


def unique_ids(tables: list[Table], what: str) -> None:
    """Reject two entries of one kind with the same id, and ids holding a separator."""
    seen: set[str] = set()
    for t in tables:
        ident = t.name("id")
        if ident in seen:
            raise t.fail("id", f"duplicate {what} id {ident!r}; ids must be unique")
        seen.add(ident)


def _control(text: str) -> bool:
    """Whether ``text`` holds a control character (NUL, newline, escape, ...)."""
    return any(unicodedata.category(c) in ("Cc", "Cf", "Cs", "Zl", "Zp") for c in text)


def _show(value: Any, most: int = 60, quote: bool = True) -> str:
    """``repr(value)`` cut to ``most`` characters, so an error stays one readable line."""
    text = repr(value) if quote else str(value)
    if not quote and _control(text):
        text = repr(text)
    return text if len(text) <= most else f"{text[:most]}... ({len(text)} characters)"


def _kind(value: Any) -> str:
    return {dict: "a table", list: "a list", str: "a string", bool: "a boolean"}.get(
        type(value), type(value).__name__
    )
