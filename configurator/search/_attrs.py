"""The names of the user attributes a trial carries: one place for the objective that writes
them, the sampler and the evaluation check that read them (and results, recording)."""

#: ``design`` is the design as evaluated (refined); ``proposal`` the key of what the sampler proposed.
ATTR_DESIGN, ATTR_RESULT, ATTR_EVAL_SECONDS, ATTR_PROPOSAL = "design", "result", "eval_seconds", "proposal"
#: Set on a trial whose design was evaluated before in this study (its result is that one's):
#: the project's sampler counts such trials among the bad ones only (search/_sampler.py).
ATTR_DUPLICATE = "duplicate"
ATTR_TARGET = "target_"  #: prefix of the per-target attributes: target_1, target_2, ...
#: The catalog's measures of a trial's design (mass [kg], price) when the task's objectives or
#: limits use them (objectives._registry.CATALOG_MEASURES), so the outputs need no catalog to read them.
ATTR_MEASURES = "measures"
