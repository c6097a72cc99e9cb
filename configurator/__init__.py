"""Task-driven design of modular robot arms: tasks, evaluation, search.

``evaluate(chain, targets)`` solves the inverse kinematics of every target on a
:class:`grammar.SerialChain` and returns the paper's E_x [m] and E_tau [N m] with the postures
behind them; ``load_task`` reads a task file and ``run_search`` runs the multi-objective TPE
over a catalog's grammar. CasADi and Optuna load on first use, not on import.
"""

from __future__ import annotations

from typing import Any

from ._errors import ConfiguratorError, TaskError
from .task._target import Target
from .task._task import Task, load_task

_LAZY = {
    "Evaluation": ".evaluation._evaluate",
    "evaluate": ".evaluation._evaluate",
    "IKOptions": ".kinematics._ik",
    "IKSolution": ".kinematics._ik",
    "solve_ik": ".kinematics._ik",
    "SearchSettings": ".search._workers",
    "run_search": ".search._workers",
}

__all__ = [
    "ConfiguratorError",
    "Evaluation",
    "IKOptions",
    "IKSolution",
    "SearchSettings",
    "Target",
    "Task",
    "TaskError",
    "evaluate",
    "load_task",
    "run_search",
    "solve_ik",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module 'configurator' has no attribute {name!r}; public names are {', '.join(__all__)}")
