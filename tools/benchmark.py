#!/usr/bin/env python3
"""Benchmark: figures from one run on one machine, as ratios against baselines of the same run.

    python tools/benchmark.py [--skip-paper] [--reference-seconds S]

1. the harness (fmpy, Python master): microseconds per communication step, HS20-44 on the
   good road at 55 mph, 800 ft, paper setting (5 ms steps);
2. the same two FMUs on the same case run by libcosim, an independent compiled master
   (the ``libcosimpy`` package, extra ``bench``), for a ratio;
3. the scipy monolithic reference (tests/reference, road evaluated exactly) for the same
   simulated seconds, for a ratio;
4. the wall time of ``truck-impact paper`` (every table, validation band, figures).
"""
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
import build_fmu  # noqa: E402
from harness.cases import MPH, road_case, run_case  # noqa: E402
from harness.master import fmu_path  # noqa: E402


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def harness_case():
    return road_case("HS20_44", 55 * MPH, "good", 1, "paper")


def libcosim_run(case) -> float | None:
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimSlave import CosimLocalSlave
    except ImportError:
        return None
    from fmpy import read_model_description
    log_output_level(CosimLogLevel.ERROR)
    truck, road = fmu_path(case.truck), fmu_path("RoadProfile")
    vt = {v.name: v.valueReference for v in read_model_description(str(truck)).modelVariables}
    vr = {v.name: v.valueReference for v in read_model_description(str(road)).modelVariables}

    def once():
        ex = CosimExecution.from_step_size(int(round(case.dt * 1e9)))
        t = ex.add_local_slave(CosimLocalSlave(str(truck), "truck"))
        r = ex.add_local_slave(CosimLocalSlave(str(road), "road"))
        for i in range(1, 7):
            ex.connect_real_variables(t, vt[f"wheel[{i}].x"], r, vr[f"wheel[{i}].x"])
            ex.connect_real_variables(r, vr[f"wheel[{i}].z"], t, vt[f"wheel[{i}].zRoad"])
        for name, value in {**case.truck_params, "speed": case.speed,
                            "startPosition": case.start_position}.items():
            ex.real_initial_value(t, vt[name], float(value))
        for name, value in case.road_params.items():
            if isinstance(value, str):
                ex.string_initial_value(r, vr[name], value)
            elif name == "seed":
                ex.integer_initial_value(r, vr[name], int(value))
            else:
                ex.real_initial_value(r, vr[name], float(value))
        ex.simulate_until(int(round(case.t_end * 1e9)))
    return best_of(once, 3)


def reference_run(case, seconds: float) -> float:
    import roadgen
    from reference.truck_reference import TruckReference
    ref = TruckReference(case.truck, case.truck_params)
    offsets = ref.wheel_offsets()
    road = case.road_params
    profile = roadgen.make_profile("psd", preset=road["roadClass"], seed=road["seed"], method=road["method"])
    tracks = ["left" if w % 2 == 0 else "right" for w in range(ref.n_wheels)]
    x0 = case.start_position + offsets

    def z_fn(t):
        return np.array([profile.evaluate(x0[w] + case.speed * t, tracks[w])[0] for w in range(ref.n_wheels)])

    def dz_fn(t):
        return np.array([profile.evaluate(x0[w] + case.speed * t, tracks[w])[1] * case.speed
                         for w in range(ref.n_wheels)])

    t_out = np.arange(0, seconds + 1e-9, case.dt)
    t0 = time.perf_counter()
    ref.simulate(seconds, z_fn, dz_fn, t_out, rtol=1e-6, atol=1e-8, max_step=1e-3)
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-paper", action="store_true")
    ap.add_argument("--reference-seconds", type=float, default=None,
                    help="simulated seconds for the scipy reference (default: the whole case)")
    a = ap.parse_args(argv)
    build_fmu.main([])
    case = harness_case()
    steps = int(round(case.t_end / case.dt))
    run_case(case)  # warm up: extraction, loading
    t_h = best_of(lambda: run_case(case))
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.system()}, "
          f"Python {platform.python_version()}")
    print(f"case: HS20-44, good road, 55 mph, {case.t_end:.2f} s simulated, dt = {case.dt} s, "
          f"{steps} communication steps")
    print(f"harness (fmpy):           {t_h:.3f} s   {t_h / steps * 1e6:.1f} us/step")
    t_l = libcosim_run(case)
    if t_l is None:
        print("libcosim:                 not installed (pip install -e '.[bench]')")
    else:
        print(f"libcosim (compiled):      {t_l:.3f} s   {t_l / steps * 1e6:.1f} us/step   "
              f"harness / libcosim = {t_h / t_l:.2f}")
    secs = a.reference_seconds or case.t_end
    t_r = reference_run(case, secs)
    t_h_same = t_h * secs / case.t_end
    print(f"scipy reference:          {t_r:.3f} s for {secs:.2f} simulated s   "
          f"reference / harness = {t_r / t_h_same:.0f}")
    if not a.skip_paper:
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "harness.cli", "paper", "--out", d], check=True,
                           cwd=ROOT, stdout=subprocess.DEVNULL)
            print(f"truck-impact paper:       {time.perf_counter() - t0:.1f} s wall")


if __name__ == "__main__":
    main()
