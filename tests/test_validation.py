"""Validation against the paper: calibration on Tables 1-4 reproduces, agreement levels of
every table do not get worse, and the paper's conclusions that hold in the model keep holding.

The bounds are the agreement this work reached (docs/calibration.md, report.md), rounded up a
little: a change that makes the agreement worse fails here."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.paper import build_tables, differences
from harness.validation import conclusions

ROOT = Path(__file__).resolve().parent.parent

# mean |ours - paper| in impact points, per table and column, with the defaults (paper setting)
BUMP_BOUNDS = {
    1: {"undamped_impact_pct": 2.0, "damped_impact_pct": 2.5},
    2: {"undamped_impact_pct": 2.0, "damped_impact_pct": 2.5},
    3: {"undamped_impact_pct": 7.0, "damped_impact_pct": 5.5},
    4: {"undamped_impact_pct": 5.0, "damped_impact_pct": 5.0},
}
ROAD_BOUNDS = {5: 24, 6: 43, 7: 47, 8: 53, 9: 44, 10: 26, 11: 42, 12: 73, 13: 30, 14: 52,
               15: {"susp_impact_pct": 27, "tire_impact_pct": 42}}
HOLDING = ["impact rises with speed in most cases",
           "speed matters little on very good and good roads, much on average and poor",
           "the poor road gives the highest impacts and the very good road the lowest"]


@pytest.fixture(scope="module")
def tables(fmus):
    return build_tables(list(range(1, 16)), "paper", seeds=5, workers=2, progress=False)


def test_every_table_has_every_row_of_the_paper(tables):
    from harness.paper import format_table, paper_rows
    for n in range(1, 16):
        rows = tables[n]
        assert [tuple(str(v) for v in r.key.values()) for r in rows] == \
            [tuple(str(float(p[k])) if k in ("speed_mph", "L2_ft") else p[k] for k in rows[0].key)
             for p in paper_rows(n)], n
        assert f"Table {n}:" in format_table(n, rows)


def test_calibration_targets_on_the_bump_tables(tables):
    for n, bounds in BUMP_BOUNDS.items():
        for col, d in differences(n, tables[n]).items():
            m = np.nanmean(np.abs(d))
            print(f"\nTable {n} {col}: mean |diff| {m:.2f} (bound {bounds[col]})")
            assert m < bounds[col]
            # the targets: tire tables under 5 points, suspension tables under 10
            assert m < (5 if n in (2, 4) else 10)


def test_road_tables_do_not_get_worse(tables):
    for n, bound in ROAD_BOUNDS.items():
        for col, d in differences(n, tables[n]).items():
            b = bound[col] if isinstance(bound, dict) else bound
            m = np.nanmean(np.abs(d))
            print(f"\nTable {n} {col}: mean |diff| {m:.2f} (bound {b})")
            assert m < b


def test_the_paper_conclusions_that_hold_keep_holding(tables):
    ours, paper = conclusions(tables, "ours"), conclusions(tables, "paper")
    for k in HOLDING:
        assert paper[k][0], k  # they hold in the paper's own tables
        assert ours[k][0], (k, ours[k][1])


def test_calibration_reproduces_the_committed_parameters(fmus):
    res = subprocess.run([sys.executable, str(ROOT / "tools" / "calibrate.py"), "--check"],
                         capture_output=True, text=True, timeout=900)
    print(res.stdout[-2000:])
    assert res.returncode == 0, res.stdout + res.stderr
    assert "reproduces the committed values" in res.stdout


def test_every_parameter_has_a_provenance_and_roads_took_no_part():
    import tomllib
    tags = {"literature", "paper-static", "paper-bump", "assumed", "calibrated"}
    for truck in ("H20_44", "HS20_44"):
        path = ROOT / "fmu_src" / truck / "parameters.toml"
        text = path.read_text()
        assert "Tables 5-15 (the road runs) take no part in any fit" in text
        for name, entry in tomllib.loads(text).items():
            assert entry["provenance"] in tags, (truck, name)
            if entry["provenance"] == "calibrated":
                assert "prior" in entry, (truck, name)
