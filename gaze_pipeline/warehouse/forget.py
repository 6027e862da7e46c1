"""A withdrawn participant's files in the warehouse and the drives folder: what ``gaze-pipeline forget``
removes there (the instance's part is ``assets/forget.py``).

Every per-driver table keeps a driver in ``<warehouse>/<table>/driver=<id>/`` (its data, its previews
and timelines, a fold's saved repeats), and a set being written in ``.txn/.<id>.*``. The deployable
model (``gaze_model/model.forest``) names the drivers it was trained on in its header; it learned from
their faces, so it goes too, or stays marked with how many withdrawn participants it was trained with
(which models those are, the caller says: storage reads no model).
"""

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

from gaze_pipeline.warehouse.drives import check_driver_id

#: The marker beside a model kept with ``--keep-models``: counts, never ids.
WITHDRAWN_MARK = "_withdrawn.json"


@dataclass(frozen=True)
class DriverFiles:
    """What of one driver the warehouse and the drives folder hold.

    Attributes
    ----------
    partitions : list of Path
        ``<table>/driver=<id>/`` folders (data, pictures, saved repeats).
    journals : list of Path
        Unfinished table-set journals of the driver (``.txn/.<id>.*``).
    models : list of Path
        Model files trained with the driver.
    drive : Path or None
        The drive folder, if there is one.
    """

    partitions: list[Path]
    journals: list[Path]
    models: list[Path]
    drive: Path | None

    def __bool__(self) -> bool:
        return bool(self.partitions or self.journals or self.models or self.drive)


def driver_files(warehouse: Path, drives: Path, driver: str, models: list[Path]) -> DriverFiles:
    """Every file of ``driver`` (checked id) in the warehouse and the drives folder; ``models``: the
    model files trained with it (``gaze_pipeline.privacy.models_trained_with``: storage reads no
    model)."""
    check_driver_id(driver, "driver")
    warehouse, drives = Path(warehouse), Path(drives)
    return DriverFiles(
        partitions=sorted(p for p in warehouse.glob(f"*/driver={driver}") if p.is_dir()),
        journals=sorted((warehouse / ".txn").glob(f".{driver}.*")),
        models=list(models),
        drive=(drives / driver) if (drives / driver).is_dir() else None,
    )


def remove_driver_files(files: DriverFiles, video: bool, keep_models: bool, withdrawn_dir: Path) -> list[str]:
    """Remove what :func:`driver_files` found; returns one line per thing removed or kept.

    Without ``video`` the drive folder moves to ``withdrawn_dir`` (a hidden folder the sensor never
    scans, so the drive is not processed again); ``keep_models`` marks each model instead of
    deleting it (:func:`mark_withdrawn`).
    """
    done = []
    for folder in files.partitions:
        shutil.rmtree(folder)
        done.append(f"removed {folder}")
    for journal in files.journals:
        if journal.is_dir():
            shutil.rmtree(journal)
        else:
            journal.unlink()
        done.append(f"removed {journal}")
    for model in files.models:
        if keep_models:
            mark_withdrawn(model)
            done.append(f"kept {model}, marked as trained with a withdrawn participant")
        else:
            model.unlink()
            (model.parent / WITHDRAWN_MARK).unlink(missing_ok=True)
            done.append(f"removed {model} (trained with the driver)")
    if files.drive is not None:
        if video:
            shutil.rmtree(files.drive)
            done.append(f"removed the drive folder {files.drive}")
        else:
            withdrawn_dir.mkdir(parents=True, exist_ok=True)
            target = withdrawn_dir / files.drive.name
            files.drive.rename(target)
            done.append(f"moved the drive folder to {target} (never scanned again; --video removes it)")
    return done


def mark_withdrawn(model: Path) -> Path:
    """Count one more withdrawn participant in the marker beside ``model`` (``_withdrawn.json``)."""
    mark = Path(model).parent / WITHDRAWN_MARK
    count = json.loads(mark.read_text()).get("withdrawn_participants", 0) if mark.is_file() else 0
    mark.write_text(json.dumps({"model": Path(model).name, "withdrawn_participants": count + 1}) + "\n")
    return mark


def withdrawn_warning(model: Path) -> str | None:
    """The warning for a model kept with ``--keep-models``, else ``None``."""
    mark = Path(model).parent / WITHDRAWN_MARK
    if not mark.is_file():
        return None
    count = json.loads(mark.read_text()).get("withdrawn_participants", 1)
    return (
        f"WARNING: {model} was trained with {count} participant(s) who withdrew their consent (kept with "
        "`gaze-pipeline forget --keep-models`); materialize gaze_model again to get a model without them"
    )
