"""Task-driven design of modular robot arms: the numerical core.

``evaluate(chain, targets)`` solves the inverse kinematics of every target on a
:class:`grammar.SerialChain` and returns the paper's E_x [m] and E_tau [N m] with the postures
behind them. The kinematics and the IK are CasADi expressions compiled once per joint count and
cached on disk (see ``configurator._compile``).
"""

from ._errors import ConfiguratorError
from ._evaluate import Evaluation, evaluate
from ._ik import IKOptions, IKSolution, Target, solve_ik

__all__ = [
    "ConfiguratorError",
    "Evaluation",
    "IKOptions",
    "IKSolution",
    "Target",
    "evaluate",
    "solve_ik",
]
