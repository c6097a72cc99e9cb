"""The exception root of the grammar package.

Every message states the rule, then the values, and names where in which file it broke, so
that the command line can print it as one line and a user can fix the file without a traceback.
"""

from __future__ import annotations


class GrammarError(Exception):
    """Root of every error the grammar package raises on purpose."""


class CatalogError(GrammarError):
    """A catalog file breaks a rule: the message names the file, the entry and the key.

    Attributes:
        path: the catalog file.
        entry: the entry id (or table) the problem is in, "" for the file as a whole.
        key: the offending key, "" when the problem is not about one key.
    """

    def __init__(self, path: str, entry: str, key: str, message: str) -> None:
        self.path, self.entry, self.key = str(path), entry, key
        where = self.path
        if entry:
            where += f": {entry}"
        if key:
            where += f": {key}"
        super().__init__(f"{where}: {message}")


class DerivationError(GrammarError):
    """A derivation names a choice the grammar does not have; the message lists the valid ones."""
