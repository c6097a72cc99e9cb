"""The exception root of the configurator package; the CLI turns these into one stderr line."""

from __future__ import annotations


class ConfiguratorError(Exception):
    """Root of every error the configurator package raises on purpose."""


class TaskError(ConfiguratorError):
    """A task file breaks a rule: the message names the file, the key and what is allowed.

    Called as ``TaskError(path, entry, key, message)`` so that grammar's TOML reader can raise it.
    """

    def __init__(self, path: str, entry: str, key: str, message: str) -> None:
        self.path, self.entry, self.key = str(path), entry, key
        where = ": ".join(p for p in (str(path), entry, key) if p)
        super().__init__(f"{where}: {message}")


class RunFailed(ConfiguratorError):
    """The search stopped on an error that is not one candidate's own failure (a worker process
    died, a bug, the storage went away): one line, exit status 1; finished trials are kept."""

    detail: str = ""  #: a traceback from the process that failed, when it was another one


class OutputError(RunFailed):
    """An output file could not be written (disk full, read-only, permissions): the message is one
    line naming the file and what to do; exit status 1, the study untouched."""
