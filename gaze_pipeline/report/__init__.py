"""The gaze report (:mod:`.report`: Markdown with PNG figures, after the paper's "Results") and the
figures beside it (:mod:`.figures`: the glance timeline)."""

from gaze_pipeline.report.figures import REGION_COLOURS, glance_timeline_figure
from gaze_pipeline.report.report import BLANK, ReportInputs, markdown_table, owlness_figure, write_report

__all__ = [
    "BLANK",
    "REGION_COLOURS",
    "ReportInputs",
    "glance_timeline_figure",
    "markdown_table",
    "owlness_figure",
    "write_report",
]
