"""Report pages: one static, self-contained HTML page per result folder (``ftc-pin report``)."""

from ftc_pin.report.folder import REPORT_FILE, ResultFolder, read_folder
from ftc_pin.report.page import render, write_report

__all__ = ["REPORT_FILE", "ResultFolder", "read_folder", "render", "write_report"]
