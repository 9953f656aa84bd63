"""The canonical log schema: one definition the simulator, ingest and the stages share."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ballbot_analysis import schema, sim
from ballbot_analysis.errors import InputError

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _table(**cols):
    base = {"t": [0.0, 0.01, 0.02], "lean_x": [0.0, np.nan, 0.01]}
    return pd.DataFrame({**base, **cols})


def test_nan_is_a_gap_counted_per_column():
    gaps = schema.check_table(_table(mouse0_x=[1.0, np.nan, np.nan]), "f.parquet")
    assert gaps == {"lean_x": 1, "mouse0_x": 2}


@pytest.mark.parametrize("cols, match", [
    ({"lean_y": [0.0, np.inf, 0.0]}, r"f.parquet: column 'lean_y': value inf at row 1"),
    ({"lean_y": ["a", "b", "c"]},
     r"column 'lean_y': non-numeric cells \(dtype \w+, first 'a'\); expected numbers \(rad\)"),
    ({"battery": [1.0, 2.0, 3.0]}, r"column 'battery' is not canonical"),
    ({"t": [0.0, np.nan, 0.02]}, r"column 't': 1 time stamps are NaN/inf \(first at row 1\)"),
    ({"t": [0.0, 0.02, 0.01]}, r"column 't': time goes backwards at row 2 \(0.02 -> 0.01\)"),
])
def test_bad_tables_name_the_column_and_row(cols, match):
    with pytest.raises(InputError, match=match):
        schema.check_table(_table(**cols), "f.parquet")


def test_indexed_patterns_and_units():
    assert schema.unit_of("mouse11_x") == "count"
    assert schema.column_spec("mouse11_x").dtype == "int64"
    assert schema.unit_of("wheel2") == "rad"
    assert schema.unit_of("u3") == "1"
    assert schema.unit_of("x_battery_v") == "1"
    assert schema.unit_of("true_lean_x") == "1"
    assert schema.unit_of("mouse_x") is None      # the index is not optional
    assert schema.unit_of("true_Lean") is None    # truth names are lower case
    assert schema.unit_of("tau_x") == "N*m"


def test_required_and_optional_columns():
    assert [c for c, s in schema.COLUMNS.items() if s.required] == ["t"]
    assert not schema.column_spec("lean_x").optional
    assert schema.column_spec("rate_x").optional
    assert schema.column_spec("u0").optional
    assert not schema.column_spec("mouse0_y").optional


def test_require_names_what_needs_the_columns():
    log = pd.DataFrame({"t": [0.0]})
    log.attrs["source"] = "run.csv"
    with pytest.raises(InputError, match=r"run.csv: missing column\(s\) yaw, tau_x needed for "
                                         r"the report; the log has t"):
        schema.require(log, ["t", "yaw", "tau_x"], "the report")
    schema.require(log, ["t"], "time")  # present: no error


def test_the_simulator_writes_only_schema_columns(simbot):
    log = sim.simulate("balancing", simbot, seed=0, duration=0.2)
    assert schema.check_table(log, "sim") == {}
    assert list(log.columns[:len(schema.ORDER)]) == list(schema.ORDER)
    assert set(log["mode"].cat.categories) == set(schema.MODES)


def test_every_named_column_is_documented():
    doc = (DOCS / "canonical-log.md").read_text()
    for name in schema.COLUMNS:
        assert re.search(rf"`{re.escape(name)}`", doc), name
    for _, spec in schema.PATTERNS:
        assert f"`{spec.name}`" in doc, spec.name
