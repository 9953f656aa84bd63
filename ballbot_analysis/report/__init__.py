"""Balancing / station-keeping / trajectory reports against the plant simulator."""

from .build import (
    KINDS,
    build_report,
    detect_kind,
    evaluate_checks,
    parse_checks,
    write_report,
    write_report_files,
)
from .metrics import detect_pushes
from .result import SCHEMA, CheckOutcome, Report

__all__ = ["KINDS", "SCHEMA", "CheckOutcome", "Report", "build_report", "detect_kind",
           "detect_pushes", "evaluate_checks", "parse_checks", "write_report", "write_report_files"]
