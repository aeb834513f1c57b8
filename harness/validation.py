"""Validation against the paper's road tables (5-15), which take no part in any fit.

Per table: the mean absolute difference in impact points and the share of cells where the
paper's value lies inside this model's 5-95 % band over the road realizations. And whether
the paper's conclusions (p. 1066-1067) hold in this model, checked the same way on the
paper's own values.
"""
from __future__ import annotations

import numpy as np

from .cases import ROAD_CLASSES
from .paper import TABLES, Row, differences

ROAD_TABLES = list(range(5, 15))


def agreement(n: int, rows: list[Row]) -> dict:
    """mean |diff| per impact column, and the share of cells inside the 5-95 % band."""
    out = {}
    for col, d in differences(n, rows).items():
        ok = ~np.isnan(d)
        inside = [r.spread[col][3] <= r.paper[col] <= r.spread[col][4]
                  for r in rows if col in r.spread and not np.isnan(r.paper.get(col, np.nan))]
        out[col] = {"mean_abs": float(np.mean(np.abs(d[ok]))), "max_abs": float(np.max(np.abs(d[ok]))),
                    "in_band": float(np.mean(inside)) if inside else float("nan"), "cells": int(ok.sum())}
    return out


def _series(rows, value):
    """{(road): [(speed, impact)]} for a road table."""
    out = {}
    for r in rows:
        v = value(r)
        if not np.isnan(v):
            out.setdefault(r.key["road"], []).append((r.key["speed_mph"], v))
    return out


def conclusions(tables: dict, source: str = "ours") -> dict:
    """Each conclusion of the paper: (holds?, the measure behind it)."""
    val = (lambda r, c="impact_pct": r.ours.get(c, np.nan)) if source == "ours" else \
        (lambda r, c="impact_pct": r.paper.get(c, np.nan))
    out = {}
    # 1. impact rises with speed in most cases
    slopes = []
    for n in ROAD_TABLES:
        for pts in _series(tables[n], val).values():
            v, imp = np.array(pts).T
            slopes.append(np.polyfit(v, imp, 1)[0])
    share = float(np.mean(np.array(slopes) > 0))
    out["impact rises with speed in most cases"] = (share > 0.5, f"{share * 100:.0f} % of the "
                                                    f"{len(slopes)} (table, road) series rise")
    # 2. speed matters little on very good and good roads, much on average and poor
    ranges = {c: [] for c in ROAD_CLASSES}
    for n in ROAD_TABLES:
        for road, pts in _series(tables[n], val).items():
            imp = np.array(pts)[:, 1]
            ranges[road].append(np.ptp(imp))
    smooth = np.mean(ranges["very_good"] + ranges["good"])
    rough = np.mean(ranges["average"] + ranges["poor"])
    out["speed matters little on very good and good roads, much on average and poor"] = (
        rough > 2 * smooth, f"range over speed: {smooth:.1f} points (very good, good) against "
                            f"{rough:.1f} (average, poor)")
    # 3. poor road highest, very good lowest
    hits, total = 0, 0
    for n in ROAD_TABLES:
        by_speed = {}
        for r in tables[n]:
            by_speed.setdefault(r.key["speed_mph"], {})[r.key["road"]] = val(r)
        for v, d in by_speed.items():
            if len(d) == 4 and not any(np.isnan(x) for x in d.values()):
                total += 1
                hits += d["poor"] == max(d.values()) and d["very_good"] == min(d.values())
    share = hits / total
    out["the poor road gives the highest impacts and the very good road the lowest"] = (
        share >= 0.9, f"{hits} of {total} (table, speed) cells")
    # 4. tractor-axle tire impacts exceed trailer-axle ones
    t13 = {tuple(r.key.values())[1:]: val(r) for r in tables[13]}
    t14 = {tuple(r.key.values())[1:]: val(r) for r in tables[14]}
    pairs = [(t13[k], t14[k]) for k in t13 if k in t14 and not np.isnan(t13[k]) and not np.isnan(t14[k])]
    share = float(np.mean([a > b for a, b in pairs]))
    out["tractor-axle tire impacts exceed trailer-axle ones (Tables 13-14)"] = (
        share > 0.75, f"{share * 100:.0f} % of {len(pairs)} cells")
    # 5. L2: highest impacts at 14-16 and 26-28 ft (tire columns of the steer and tractor axles)
    where = []
    for axle in ("steer", "tractor"):
        rows = [r for r in tables[15] if r.key["axle"] == axle]
        imp = [val(r, "tire_impact_pct") for r in rows]
        where.append(rows[int(np.nanargmax(imp))].key["L2_ft"])
    holds = all(w in (14, 16, 26, 28) for w in where)
    out["L2: the highest impacts at 14-16 and 26-28 ft"] = (
        holds, "tire impact highest at L2 = " + ", ".join(f"{w:g} ft" for w in where) + " (steer, tractor)")
    return out


def validation_markdown(tables: dict, mean_seeds: int, band_seeds: int, sensitivity: dict | None = None) -> list[str]:
    md = ["## Validation: Tables 5-15 (not used in any fit)", "",
          f"Our value is the mean over road seeds 1-{mean_seeds} (the paper averaged five "
          f"simulations); the band is the 5-95 % range over seeds 1-{band_seeds}.", "",
          "| table | column | mean abs diff | max abs diff | paper inside our 5-95 % band |",
          "|---|---|---|---|---|"]
    for n in range(5, 16):
        for col, a in agreement(n, tables[n]).items():
            md.append(f"| {n} | {col} | {a['mean_abs']:.2f} | {a['max_abs']:.2f} | {a['in_band'] * 100:.0f} % |")
    md += ["", "### The paper's conclusions", "", "| conclusion | in the paper's tables | in this model |",
           "|---|---|---|"]
    ours, paper = conclusions(tables, "ours"), conclusions(tables, "paper")
    for k in ours:
        md.append(f"| {k} | {'holds' if paper[k][0] else 'does not hold'} ({paper[k][1]}) | "
                  f"{'holds' if ours[k][0] else 'does not hold'} ({ours[k][1]}) |")
    if sensitivity:
        md += ["", "### Sensitivity to the road roughness (a diagnosis, not a fit)", "",
               "The road tables come out higher than the paper's. The same runs with the PSD scaled "
               "down (the defaults keep the paper's stated A):", "",
               "| PSD scale | " + " | ".join(f"T{n}" for n in range(5, 16)) + " |",
               "|---|" + "---|" * 11]
        for scale, diffs in sensitivity.items():
            md.append(f"| {scale:g} | " + " | ".join(f"{d:.1f}" for d in diffs) + " |")
        md += ["", "Mean absolute difference (impact points; Table 15: tire column). A PSD scaled by 1/5 is "
               "what driving on the average of five independent profiles gives, and the paper's Figs. "
               "14-17 show such averages; the paper does not say which profile its trucks drove on."]
    return md + [""]


__all__ = ["agreement", "conclusions", "validation_markdown", "TABLES"]
