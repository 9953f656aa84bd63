"""Balancing / station-keeping / trajectory reports against the plant simulator."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "KINDS",
    "SCHEMA",
    "CheckOutcome",
    "Report",
    "build_report",
    "detect_kind",
    "detect_pushes",
    "evaluate_checks",
    "parse_checks",
    "write_report",
    "write_report_files",
]

__getattr__, __dir__ = attach(__name__, {
    "CheckOutcome": ".result",
    "KINDS": ".build",
    "Report": ".result",
    "SCHEMA": ".result",
    "build_report": ".build",
    "detect_kind": ".build",
    "detect_pushes": ".metrics",
    "evaluate_checks": ".build",
    "parse_checks": ".build",
    "write_report": ".build",
    "write_report_files": ".build",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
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
