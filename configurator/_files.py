"""Names of the files in a run folder: one place for every reader and writer of them."""

JOURNAL_NAME = "study.journal"  #: the Optuna journal (the study), when no --storage URL is given
RECORDING_NAME = "candidates.rrd"  #: the Rerun recording of every candidate
TRIALS_NAME = "trials.csv"
PARETO_NAME = "pareto.json"
PLOT_NAME = "pareto.png"
DESIGNS_DIR = "designs"
RUN_INFO_NAME = "run.json"  #: which study the folder holds and where (results/_task_copy.py)
