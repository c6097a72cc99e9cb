"""The samplers a task may choose, in a module of its own: the command line's help lists them
without importing the task reader (and grammar behind it)."""

#: Samplers a task may choose: the project's TPE, the plain multivariate TPE before it (issue 12),
#: Optuna's NSGA-II and random search, and those two given the default's refinement
#: (which samplers refine: search._search.REFINED).
SAMPLERS = ("tpe", "tpe-plain", "nsga2", "random", "nsga2-refine", "random-refine")
