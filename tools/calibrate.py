#!/usr/bin/env python3
"""Calibrate the trucks' unknown parameters on the paper's step-bump tables (1-4) only.

    python tools/calibrate.py            # fit both trucks, write the parameter files
    python tools/calibrate.py --check    # fit again and compare with the committed values

The fit is a bounded least-squares (scipy.optimize.least_squares, deterministic) of the
impact factors of Tables 1-2 (H20-44) and 3-4 (HS20-44), undamped and damped, every axle and
speed, computed with the paper-faithful setting (RK4 at 5 ms). It starts from each
parameter's ``prior`` (the assumed value before any fit), so a rerun gives the same values.
Tables 5-15 (the road runs) take no part: they are the validation.

The fitted values are written into ``fmu_src/<truck>/parameters.toml`` with provenance
``calibrated``, and the fit report into ``docs/calibration.md``.
"""
from __future__ import annotations

import argparse
import re
import sys
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from harness.common import build_fmu_module
from harness.paper import build_tables, differences

ROOT = Path(__file__).resolve().parent.parent
build_fmu = build_fmu_module()

# What is fitted, with physically sensible bounds (relative to the prior unless absolute).
# The bumps load both wheel lines equally, so nothing about roll (roll inertias, spring and
# tire tracks) can be learnt from Tables 1-4; those stay 'assumed'.
FITS = {
    "H20_44": {
        "tables": [1, 2],
        "params": {
            "axle[1].frictionForce": (0.0, 0.30 * 16476.5),    # N, up to 30 % of the static load
            "axle[2].frictionForce": (0.0, 0.30 * 59783.3),
            "axle[1].springStiffness": (0.5, 2.0),             # x prior
            "axle[2].springStiffness": (0.5, 2.0),
            "body.pitchInertia": (0.5, 2.0),
        },
    },
    "HS20_44": {
        "tables": [3, 4],
        "params": {
            "axle[1].frictionForce": (0.0, 0.30 * 12966.4),
            "axle[2].frictionForce": (0.0, 0.30 * 63133.5),
            "axle[3].frictionForce": (0.0, 0.30 * 64823.6),
        },
    },
}
# the stick stiffness of every axle is fitted as one ratio to its spring rate, per truck
STICK_RATIO = (2.0, 30.0)
ABSOLUTE = {"frictionForce"}


def param_file(truck: str) -> Path:
    return ROOT / "fmu_src" / truck / "parameters.toml"


def load(truck: str) -> dict:
    with open(param_file(truck), "rb") as f:
        return tomllib.load(f)


def prior(entry) -> float:
    return float(entry.get("prior", entry["value"]))


class Problem:
    """Map the unit cube to parameter values; residuals = impact differences."""

    def __init__(self, truck: str, executor):
        self.truck, self.executor = truck, executor
        self.fit = FITS[truck]
        table = load(truck)
        self.names = list(self.fit["params"])
        self.lo, self.hi = [], []
        for name in self.names:
            a, b = self.fit["params"][name]
            p = prior(table[name])
            if name.split(".")[-1] in ABSOLUTE:
                self.lo.append(a)
                self.hi.append(b)
            else:
                self.lo.append(a * p)
                self.hi.append(b * p)
        self.lo.append(STICK_RATIO[0])
        self.hi.append(STICK_RATIO[1])
        self.lo, self.hi = np.array(self.lo), np.array(self.hi)
        n_axles = 2 if truck == "H20_44" else 3
        self.springs = {j: table[f"axle[{j}].springStiffness"] for j in range(1, n_axles + 1)}
        start = [prior(table[n]) for n in self.names]
        ratio = prior(table["axle[1].frictionStiffness"]) / prior(table["axle[1].springStiffness"])
        self.u0 = self.to_unit(np.array(start + [ratio]))
        self.evaluations = 0

    def to_unit(self, v):
        return np.clip((v - self.lo) / (self.hi - self.lo), 0, 1)

    def values(self, u) -> dict:
        v = self.lo + np.asarray(u) * (self.hi - self.lo)
        out = dict(zip(self.names, v[:-1]))
        for j, entry in self.springs.items():
            k = out.get(f"axle[{j}].springStiffness", prior(entry))
            out[f"axle[{j}].frictionStiffness"] = v[-1] * k
        return {k: float(x) for k, x in out.items()}

    def tables(self, u):
        return build_tables(self.fit["tables"], "paper", params=self.values(u),
                            executor=self.executor, progress=False)

    def residuals(self, u) -> np.ndarray:
        self.evaluations += 1
        tabs = self.tables(u)
        r = np.concatenate([d for n in self.fit["tables"] for d in differences(n, tabs[n]).values()])
        return r[~np.isnan(r)]


def summarize(tabs, numbers) -> list[tuple]:
    rows = []
    for n in numbers:
        for col, d in differences(n, tabs[n]).items():
            d = d[~np.isnan(d)]
            rows.append((n, col, float(np.mean(np.abs(d))), float(np.max(np.abs(d)))))
    return rows


def calibrate(truck: str, executor, max_nfev: int = 60):
    prob = Problem(truck, executor)
    before = summarize(prob.tables(prob.u0), prob.fit["tables"])
    sol = least_squares(prob.residuals, prob.u0, bounds=(0, 1), diff_step=0.02, x_scale=0.2,
                        max_nfev=max_nfev, method="trf")
    after_tabs = prob.tables(sol.x)
    after = summarize(after_tabs, prob.fit["tables"])
    # sensitivity: what a 1-sigma change of each value is, from the Jacobian at the optimum
    J = sol.jac
    dof = max(1, len(sol.fun) - len(sol.x))
    s2 = float(sol.fun @ sol.fun) / dof
    try:
        cov = np.linalg.pinv(J.T @ J) * s2
        sigma_u = np.sqrt(np.clip(np.diag(cov), 0, None))
    except np.linalg.LinAlgError:
        sigma_u = np.full(len(sol.x), np.inf)
    sensitivity = np.linalg.norm(J, axis=0)
    return prob, sol, before, after, sigma_u, sensitivity


def write_values(truck: str, values: dict, note: str):
    path = param_file(truck)
    text = path.read_text()
    table = load(truck)
    for name, value in values.items():
        line_re = re.compile(r'^("' + re.escape(name) + r'"\s*=\s*\{)(.*)(\}\s*)$', re.M)
        m = line_re.search(text)
        if not m:
            raise SystemExit(f"{path}: no line for {name}")
        body = m.group(2)
        body = re.sub(r"value = [^,]+,", f"value = {value:.6g},", body, count=1)
        if "prior =" not in body:
            body = body.replace(f"value = {value:.6g},",
                                f"value = {value:.6g}, prior = {prior(table[name])!r},", 1)
        body = re.sub(r'provenance = "[^"]*"', 'provenance = "calibrated"', body)
        body = re.sub(r'note = "[^"]*"', f'note = "{note}"', body)
        text = text[:m.start()] + m.group(1) + body + m.group(3) + text[m.end():]
    path.write_text(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="fit and compare with the committed values (rtol 1e-3) without writing")
    ap.add_argument("--trucks", nargs="*", default=list(FITS))
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    build_fmu.main([])
    report = ["# Calibration on Tables 1-4", "",
              "Generated by `python tools/calibrate.py`: bounded least squares of the impact factors "
              "of the step-bump tables (paper-faithful setting: RK4 at 5 ms), every axle, speed and "
              "damping case. Tables 5-15 are not used. Fitted values are in the parameter files "
              "with provenance `calibrated` and their prior (the assumed start value).", ""]
    mismatch = []
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        for truck in a.trucks:
            t0 = time.perf_counter()
            prob, sol, before, after, sigma_u, sens = calibrate(truck, ex)
            values = prob.values(sol.x)
            el = time.perf_counter() - t0
            print(f"{truck}: {prob.evaluations} evaluations in {el:.0f} s, status {sol.status}")
            for name, v in values.items():
                print(f"  {name} = {v:.6g}")
            for (n, col, m0, x0), (_, _, m1, x1) in zip(before, after):
                print(f"  Table {n} {col}: mean |diff| {m0:.2f} -> {m1:.2f}, max {x0:.2f} -> {x1:.2f}")
            if a.check:
                table = load(truck)
                for name, v in values.items():
                    if not np.isclose(table[name]["value"], v, rtol=1e-3):
                        mismatch.append(f"{truck} {name}: committed {table[name]['value']}, fit {v:.6g}")
                continue
            write_values(truck, values, "fitted to Tables 1-4 by tools/calibrate.py")
            report += [f"## {truck}", "",
                       f"{prob.evaluations} model evaluations ({el:.0f} s on 2 workers), "
                       f"least_squares status {sol.status}.", "",
                       "| parameter | prior | fitted | 1-sigma (share of the bounds) | sensitivity |",
                       "|---|---|---|---|---|"]
            table = load(truck)
            names = prob.names + ["frictionStiffness / springStiffness"]
            fitted = list(sol.x)
            for k, name in enumerate(names):
                if k < len(prob.names):
                    pri, val = prior(table[name]), values[name]
                else:
                    pri = prob.lo[-1] + prob.u0[-1] * (prob.hi[-1] - prob.lo[-1])
                    val = prob.lo[-1] + fitted[-1] * (prob.hi[-1] - prob.lo[-1])
                flag = " (poorly constrained)" if sigma_u[k] > 0.25 or sens[k] < 1.0 else ""
                if min(fitted[k], 1 - fitted[k]) < 1e-3:
                    flag += " (at its bound)"
                report.append(f"| {name} | {pri:.6g} | {val:.6g} | {sigma_u[k]:.2f}{flag} | {sens[k]:.1f} |")
            report += ["", "| table | column | mean abs diff before | after | max before | after |",
                       "|---|---|---|---|---|---|"]
            for (n, col, m0, x0), (_, _, m1, x1) in zip(before, after):
                report.append(f"| {n} | {col} | {m0:.2f} | {m1:.2f} | {x0:.2f} | {x1:.2f} |")
            report += ["", "Not constrained by Tables 1-4 (the bumps load both wheel lines alike, so no "
                       "roll is excited): roll inertias, spring and tire tracks; they keep their "
                       "assumed values.", ""]
    if a.check:
        if mismatch:
            print("calibration does not reproduce the committed values:\n  " + "\n  ".join(mismatch))
            return 1
        print("calibration reproduces the committed values")
        return 0
    (ROOT / "docs" / "calibration.md").write_text("\n".join(report) + "\n")
    build_fmu.main([])
    return 0


if __name__ == "__main__":
    sys.exit(main())
