"""Names of the files in a run folder: one place for every reader and writer of them."""

JOURNAL_NAME = "study.journal"  #: the Optuna journal (the study), when no --storage URL is given
RECORDING_NAME = "candidates.rrd"  #: the Rerun recording of every candidate
TRIALS_NAME = "trials.csv"
PARETO_NAME = "pareto.json"
PLOT_NAME = "pareto.png"
DESIGNS_DIR = "designs"
TASK_COPY = "task.json"  #: the task as the run used it
CATALOG_COPY = "catalog.toml"  #: a verbatim copy of the task's catalog
RUN_INFO = "run.json"  #: where the study lives

#: Every name an output set publishes in the run folder, as a link into ``.outputs/current``.
OUTPUT_NAMES = (TRIALS_NAME, PARETO_NAME, PLOT_NAME, DESIGNS_DIR, RECORDING_NAME, TASK_COPY, CATALOG_COPY, RUN_INFO)
#: The folder of output sets, and its lock (made by the first write, before anything else in it).
OUTPUTS_DIR, OUTPUTS_LOCK = ".outputs", ".lock"
