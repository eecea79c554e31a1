"""The Task Assigner (paper Section 3, Figure 2): minimum-cost joint choice of vehicles and constraint values.

>>> from collabtask.assign import Problem, solve
>>> solve(Problem(n_tasks=0, bids=())).feasible
True

Solvers are strategies chosen by name from :data:`SOLVERS`: ``exact`` (the
default: the proven optimum over the sample points), ``brute-force`` (the
paper's algorithm, the oracle) and ``greedy`` (independent single-item
auctions, the baseline).
"""

from ._brute import BruteForce, BudgetExceeded
from ._check import violations
from ._exact import Exact
from ._greedy import Greedy
from ._model import Assignment, Bid, Problem, Solution, prepare
from ._solver import SOLVERS, Solver, solve

__all__ = [
    "SOLVERS",
    "Assignment",
    "Bid",
    "BruteForce",
    "BudgetExceeded",
    "Exact",
    "Greedy",
    "Problem",
    "Solution",
    "Solver",
    "prepare",
    "solve",
    "violations",
]
