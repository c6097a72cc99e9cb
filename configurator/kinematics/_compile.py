"""Compile a CasADi function to a shared library once, cache it on disk, load it everywhere.

The IK functions are generated as C (``casadi.CodeGenerator``), compiled with ``gcc -O2`` and
loaded with ``casadi.external``: a 10-target candidate takes 0.8 ms (3 joints) to 1.7 ms
(6 joints) instead of 3 to 9 ms in CasADi's virtual machine. Compiling takes 1-2 s per
function; it happens once per machine and key, never per candidate.

Cache: ``$CONFIGURATOR_CACHE`` if set, else ``$XDG_CACHE_HOME/configurator`` (default
``~/.cache/configurator``), sub-folder ``casadi``. A file's name carries a hash of the CasADi
version, the machine, the compiler command and the generated C source itself, so anything that
changes the function (the code that builds it, a constant baked into it such as grammar's
``GRAVITY``, a size or an iteration count) or upgrading CasADi rebuilds instead of loading a
stale library; the expressions are built (milliseconds) in every process to find the key.
Several processes may start at once: one holds a file lock on the entry
(:mod:`configurator._lock`) and compiles into a temporary file that it renames into place
(``os.replace`` is atomic), the others wait on the lock and then load the finished file; a
reader never sees a half-written library.

``CONFIGURATOR_JIT=0`` uses the uncompiled function (slower, same numbers); so does a missing
compiler or a failed compilation, with a warning.

:class:`BatchCall` evaluates a per-sample function on a batch through CasADi's buffer interface:
the usual ``function(*numpy_arrays)`` spent a third of a 4-joint IK call converting arguments
and results between numpy and DM.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import threading
import warnings
from pathlib import Path
from typing import Callable

import casadi as ca
import numpy as np

from .._lock import file_lock

_COMPILER = ["gcc", "-O2", "-shared", "-fPIC"]
_loaded: dict[str, ca.Function] = {}


def cache_dir() -> Path:
    """Where compiled libraries live (module docstring)."""
    root = os.environ.get("CONFIGURATOR_CACHE")
    if root:
        return Path(root) / "casadi"
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "configurator" / "casadi"


def _code(name: str, function: ca.Function) -> str:
    """The C source of ``function`` as it is compiled."""
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    cg.add(function)
    return cg.dump()


def _code_hash(code: str) -> str:
    h = hashlib.sha256()
    h.update(ca.__version__.encode())
    h.update(platform.machine().encode())
    h.update(" ".join(_COMPILER).encode())
    h.update(code.encode())
    return h.hexdigest()[:16]


def jit_enabled() -> bool:
    """False when ``CONFIGURATOR_JIT=0``."""
    return os.environ.get("CONFIGURATOR_JIT", "1") != "0"


def compiled(name: str, build: Callable[[], ca.Function]) -> ca.Function:
    """The function ``build()`` returns (its name must be ``name``), compiled and cached.

    ``build`` runs every time (tens of milliseconds): the cache key is a hash of the C source it
    generates, so any number baked into the expressions (gravity, iteration counts, sizes) or a
    change anywhere in the code that builds them selects another library.

    Args:
        name: the function's name, also the C symbol; a valid C identifier.
        build: makes the CasADi function.
    """
    function = build()
    if not jit_enabled():
        return function
    if shutil.which(_COMPILER[0]) is None:
        warnings.warn(f"configurator: no {_COMPILER[0]} on PATH; using the slower uncompiled {name}")
        return function
    code = _code(name, function)
    tag = f"{name}-{_code_hash(code)}"
    if tag in _loaded:
        return _loaded[tag]
    try:
        loaded = ca.external(name, str(_library(tag, code)))
    except (OSError, RuntimeError, subprocess.CalledProcessError) as exc:
        warnings.warn(f"configurator: compiling {name} failed ({exc}); using the slower uncompiled function")
        return function
    _loaded[tag] = loaded
    return loaded


def _library(tag: str, code: str) -> Path:
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / f"{tag}.so"
    if target.exists():
        return target
    # Whoever gets the lock first compiles; the rest find the file when they get it.
    with file_lock(folder / f"{tag}.lock"):
        if not target.exists():
            _compile(code, target)
    return target


def _compile(code: str, target: Path) -> None:
    with tempfile.TemporaryDirectory(dir=target.parent, prefix=".build-") as tmp:
        source, library = Path(tmp) / "function.c", Path(tmp) / "function.so"
        source.write_text(code)
        subprocess.run([*_COMPILER, "-o", str(library), str(source), "-lm"], check=True, capture_output=True)
        os.replace(library, target)


class BatchCall:
    """``function`` mapped over ``batch`` samples, evaluated on bound numpy buffers.

    The first ``per_sample`` inputs get one column per sample; the others are shared by all.
    One object per (function, batch) is meant to be cached and reused; a lock makes concurrent
    calls from threads wait for each other instead of sharing the buffers.
    """

    def __init__(self, function: ca.Function, batch: int, per_sample: int) -> None:
        shared = list(range(per_sample, function.n_in()))
        self.batch = batch
        self.map = function.map(f"{function.name()}_x{batch}", "serial", batch, shared, [])
        self._buffer, self._evaluate = self.map.buffer()
        self._args = [np.zeros(self.map.nnz_in(i)) for i in range(self.map.n_in())]
        self._out = np.zeros(self.map.nnz_out(0))
        for i, a in enumerate(self._args):
            self._buffer.set_arg(i, memoryview(a))
        self._buffer.set_res(0, memoryview(self._out))
        self._lock = threading.Lock()

    def __call__(self, *inputs: np.ndarray | float) -> np.ndarray:
        """(batch, rows of the output) array; per-sample inputs are (rows, batch) arrays."""
        with self._lock:
            for a, x in zip(self._args, inputs):
                a[:] = np.ravel(x, order="F")
            self._evaluate()
            if self._buffer.ret() != 0:
                raise RuntimeError(f"{self.map.name()} returned {self._buffer.ret()}")
            return self._out.reshape(self.batch, -1).copy()
