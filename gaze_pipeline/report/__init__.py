"""The gaze report (:mod:`.report`: Markdown, after the paper's "Results") and its figures
(:mod:`.figures`: the paper's figures as PNGs, and the glance timeline)."""

from gaze_pipeline.report.figures import BLANK, REGION_COLOURS, glance_timeline_figure, owlness_figure
from gaze_pipeline.report.report import ReportInputs, markdown_table, write_report

__all__ = [
    "BLANK",
    "REGION_COLOURS",
    "ReportInputs",
    "glance_timeline_figure",
    "markdown_table",
    "owlness_figure",
    "write_report",
]
