"""Balancing / station-keeping / trajectory reports against the plant simulator."""

from .build import (
    KINDS,
    SCHEMA,
    Report,
    build_report,
    detect_kind,
    evaluate_checks,
    parse_checks,
    write_report,
    write_report_files,
)
from .metrics import detect_pushes

__all__ = ["KINDS", "SCHEMA", "Report", "build_report", "detect_kind", "detect_pushes",
           "evaluate_checks", "parse_checks", "write_report", "write_report_files"]
