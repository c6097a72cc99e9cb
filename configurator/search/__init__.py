"""The design space over the grammar and the multi-objective Optuna search."""
