"""The copy of the task a run folder keeps, so later commands need only the folder.

``task.json`` holds the task's tables as read, with the settings the run used (joint counts,
budget, seed, sampler after command-line overrides) and the catalog pointing at ``catalog.toml``,
a verbatim copy of the catalog file (its tables when it names mesh files, which it names relative
to itself: the tables hold their absolute paths). ``run.json`` says where the study lives.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from .._errors import ConfiguratorError
from .._files import CATALOG_COPY, RUN_INFO, TASK_COPY
from ..task._task import Task, task_from_dict


def write_task_copy(folder: Path, task: Task, storage: str | None) -> None:
    """Write task.json, catalog.toml and run.json into ``folder`` (an output set being written)."""
    from ..search._storage import describe_url

    document: dict[str, Any] = json.loads(json.dumps(task.document or {}))
    document["catalog"] = CATALOG_COPY
    document.setdefault("search", {}).update(joints=list(task.joints), trials=task.trials, seed=task.seed,
                                             sampler=task.sampler)
    (folder / TASK_COPY).write_text(json.dumps(document, indent=1) + "\n")
    catalog = task.catalog
    meshes = any(p.mesh for p in (*catalog.modules, *catalog.attachments, *catalog.base_mounts))
    if task.catalog_path.is_file() and not meshes:
        shutil.copyfile(task.catalog_path, folder / CATALOG_COPY)
    else:  # a catalog built in code, or one naming mesh files relative to itself: its tables (mesh paths absolute)
        from grammar._toml import toml_text

        (folder / CATALOG_COPY).write_text(toml_text(task.catalog.document))
    info = {"study": task.name, "storage": describe_url(storage) if storage else None, "source": str(task.path)}
    (folder / RUN_INFO).write_text(json.dumps(info, indent=1) + "\n")


def read_task_copy(run_dir: Path) -> tuple[Task, str | None]:
    """The task a run folder keeps and its storage URL (None: the journal in the folder; a URL
    whose password was hidden comes back with ``***``)."""
    run_dir = Path(run_dir)
    path = run_dir / TASK_COPY
    if not path.is_file():
        raise ConfiguratorError(f"{run_dir}: no {TASK_COPY} (not a run folder, or its first solve was stopped "
                                "before writing outputs: run configurator solve TASK --out again)")
    task = task_from_dict(json.loads(path.read_text()), source=path, relative_to=run_dir)
    info_path = run_dir / RUN_INFO
    storage = json.loads(info_path.read_text()).get("storage") if info_path.is_file() else None
    return task, storage
