"""The coding scheme: a study's annotation labels, the gaze regions they map to, which regions are
on the road, the aliases a tool's codes map from, and a nominal gaze direction per region.

A scheme is a TOML file (the default, the paper's 11 labels and 6 regions, is
``gaze_pipeline/schemes/paper.toml``; its comments document the format). The label and region lists
the rest of the project uses (:data:`gaze_pipeline.annotations.LABELS` and friends) are read from
the default file, so the code keeps no list of its own.

The scheme is part of the project's config, set once by an operator: ``$GAZE_SCHEME`` names the
file (:func:`active_scheme`), ``--scheme FILE`` on ``synth`` and ``demo`` sets it for a run; unset,
the paper's.
"""

import hashlib
import json
import os
import tomllib
from dataclasses import dataclass, replace
from importlib.resources import files
from pathlib import Path

from gaze_pipeline.errors import GlanceError


class SchemeError(GlanceError):
    """A coding scheme file that cannot be used; the message names the file and what to change."""


@dataclass(frozen=True)
class CodingScheme:
    """A parsed, checked coding scheme.

    Attributes
    ----------
    name : str
    labels : tuple of str
        Every label: in the file's ``labels`` order, else the regions' in region order, then the
        excluded ones.
    regions : tuple of str
        The gaze regions, in order (the classifier's classes).
    region_of_label : dict of str to str
        Label -> region; excluded labels are absent.
    on_road : tuple of str
        The regions on the road; eyes-off-road counts the others.
    aliases : dict of str to str
        A tool's code -> a label.
    directions : dict of str to tuple of float
        Region -> nominal gaze (yaw, pitch), degrees, yaw positive to the driver's right.
    path : Path or None
        The file it was read from.
    """

    name: str
    labels: tuple[str, ...]
    regions: tuple[str, ...]
    region_of_label: dict[str, str]
    on_road: tuple[str, ...]
    aliases: dict[str, str]
    directions: dict[str, tuple[float, float]]
    path: Path | None = None

    @property
    def off_road(self) -> tuple[str, ...]:
        """The regions eyes-off-road counts, in order."""
        return tuple(r for r in self.regions if r not in self.on_road)

    def fingerprint(self) -> str:
        """A digest of what a trained model depends on: the regions in order, the label -> region
        mapping and the on-road regions (not the aliases, the name or the directions)."""
        key = {
            "regions": self.regions,
            "labels": sorted(self.region_of_label.items()),
            "on_road": self.on_road,
        }
        return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]

    def digest(self) -> str:
        """A digest of everything in the scheme that changes a table: the fingerprint's fields and the
        labels and aliases (which codes of a drive's annotations read as which label). Not the name
        or the directions, which only the renderer reads."""
        key = {
            "fingerprint": self.fingerprint(),
            "labels": self.labels,
            "aliases": sorted(self.aliases.items()),
        }
        return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]

    def label_of_region(self, region: str) -> str:
        """The label a glance to ``region`` is written with in a file for a coder to correct: the
        region's first label (in ``labels`` order), so the corrected file reads back in the scheme.
        Each of the paper's regions is its own first label."""
        return next(label for label in self.labels if self.region_of_label.get(label) == region)

    def with_mapping(self, region_of_label: dict[str, str]) -> "CodingScheme":
        """The same scheme with another label -> region mapping (the ``features`` config's, when an
        operator changed it), so what a model records is what it learned."""
        return replace(self, region_of_label=dict(region_of_label))

    def as_dict(self) -> dict:
        """What a model header and a table's stamp record of the scheme."""
        return {
            "name": self.name,
            "fingerprint": self.fingerprint(),
            "regions": list(self.regions),
            "region_of_label": dict(self.region_of_label),
            "on_road": list(self.on_road),
        }

    def describe(self) -> str:
        """``name (regions a, b, ...)``, for messages."""
        return f"{self.name!r} (regions {', '.join(self.regions)})"


#: Names a region cannot have: the glance tables' rows for every region and for none.
RESERVED = ("all", "none")


def read_scheme(path: str | Path) -> CodingScheme:
    """Read and check a coding scheme file.

    Raises
    ------
    SchemeError
        On TOML that does not parse, a region without a name or labels, a region or label named
        twice, a label mapped to two regions (or to a region and ``excluded``), no on-road region,
        an alias to a label the scheme lacks, or a direction that is not two numbers of degrees.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        raise SchemeError(f"{path}: no such coding scheme file") from err
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise SchemeError(f"{path}: not a readable TOML coding scheme ({err}); fix the file") from err
    regions, region_of_label, on_road, directions = [], {}, [], {}
    for i, region in enumerate(data.get("region") or [], start=1):
        name = region.get("name") if isinstance(region, dict) else None
        labels = region.get("labels") if isinstance(region, dict) else None
        if not isinstance(name, str) or not name or not isinstance(labels, list) or not labels:
            raise SchemeError(f"{path}: [[region]] number {i} needs a name and a list of labels")
        if name in regions:
            raise SchemeError(f"{path}: region {name!r} is named twice; give each [[region]] its own name")
        if name in RESERVED:
            raise SchemeError(
                f"{path}: region {name!r}: the tables use {' and '.join(map(repr, RESERVED))} "
                "themselves (every region, no region); rename it"
            )
        regions.append(name)
        for label in labels:
            if label in region_of_label:
                raise SchemeError(
                    f"{path}: label {label!r} maps to two regions, {region_of_label[label]!r} and {name!r}; "
                    "a label belongs to one region: keep it in one [[region]]'s labels"
                )
            region_of_label[label] = name
        if region.get("on_road", False) is True:
            on_road.append(name)
        direction = region.get("direction", [0, 0])
        if not (isinstance(direction, list) and len(direction) == 2 and all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in direction)):  # fmt: skip
            raise SchemeError(f"{path}: region {name!r}: direction must be [yaw, pitch] in degrees")
        directions[name] = (float(direction[0]), float(direction[1]))
    if not regions:
        raise SchemeError(f"{path}: no [[region]]; a scheme needs at least one gaze region with its labels")
    if not on_road:
        raise SchemeError(
            f"{path}: no on-road region; set on_road = true on the region(s) of the road ahead, which "
            "eyes-off-road leaves out"
        )
    excluded = data.get("excluded", [])
    for label in excluded:
        if label in region_of_label:
            raise SchemeError(
                f"{path}: label {label!r} maps to region {region_of_label[label]!r} and is also excluded; "
                "keep it in one of them"
            )
    labels = tuple(region_of_label) + tuple(excluded)
    if "labels" in data:  # the order to list them in: the same labels, each once
        if sorted(data["labels"]) != sorted(labels):
            raise SchemeError(
                f"{path}: labels must list each label of the regions and of excluded once; it differs in "
                f"{', '.join(sorted(set(data['labels']) ^ set(labels))) or 'repeats'}"
            )
        labels = tuple(data["labels"])
    aliases = dict(data.get("aliases") or {})
    for code, label in aliases.items():
        if label not in labels:
            raise SchemeError(
                f"{path}: alias {code!r} maps to {label!r}, which is no label of the scheme "
                f"({', '.join(labels)})"
            )
    name = data.get("name", path.stem)
    return CodingScheme(
        str(name), labels, tuple(regions), region_of_label, tuple(on_road), aliases, directions, path
    )


#: The paper's scheme, the project's default.
DEFAULT_SCHEME = read_scheme(Path(str(files("gaze_pipeline") / "schemes" / "paper.toml")))


#: The environment variable that names the project's coding scheme file.
SCHEME_VARIABLE = "GAZE_SCHEME"


def is_default(scheme: CodingScheme) -> bool:
    """Whether ``scheme`` reads every table as the paper's does (its :meth:`~CodingScheme.digest`)."""
    return scheme.digest() == DEFAULT_SCHEME.digest()


def active_scheme() -> CodingScheme:
    """The project's coding scheme: the file ``$GAZE_SCHEME`` names (read and checked on every
    call, so a changed file is seen), else :data:`DEFAULT_SCHEME`.

    Raises
    ------
    SchemeError
        On a file that cannot be used; the line names the variable and the file.
    """
    path = os.environ.get(SCHEME_VARIABLE)
    if not path:
        return DEFAULT_SCHEME
    try:
        return read_scheme(Path(path).expanduser())
    except SchemeError as err:
        raise SchemeError(f"{SCHEME_VARIABLE}: {err}") from None


def versioned(code_version: str, scheme: CodingScheme) -> str:
    """An asset's Dagster code version under ``scheme``: ``code_version`` itself for the paper's
    scheme (so nothing it wrote goes stale), else with the scheme's digest, so changing the scheme
    marks what the old one wrote as needing a rerun."""
    return code_version if is_default(scheme) else f"{code_version}+scheme-{scheme.digest()}"
