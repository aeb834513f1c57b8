"""harness.master and harness.fmu: the public FMU interface the harness modules use."""
from __future__ import annotations

import ast
from pathlib import Path

import numpy as np

from harness.fmu import FMUInstance

ROOT = Path(__file__).resolve().parents[1]
PRIVATE = {"_call", "_fmu", "_raise", "_do_step", "_functions"}


def test_no_module_reaches_into_the_fmu_wrapper():
    """Only harness/fmu.py touches fmpy's instance and the wrapper's private calls."""
    found = []
    for path in sorted([*(ROOT / "harness").glob("*.py"), *(ROOT / "tools").glob("*.py")]):
        if path == ROOT / "harness" / "fmu.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Attribute) and node.attr in PRIVATE:
                found.append(f"{path.relative_to(ROOT)}:{node.lineno} .{node.attr}")
    assert found == []


def test_life_cycle_methods(fmus):
    """setup / enter / exit / reset: parameters are readable in initialization mode, a reset
    instance runs again from its start values to the same numbers."""
    with FMUInstance(fmus["H20_44"], "t", {"speed": 10.0}) as inst:
        port = inst.real_port(["wheel[1].x", "wheel[1].tireForce"])
        runs = []
        for k in range(2):
            inst.setup_experiment(0.0)
            inst.enter_initialization()
            assert inst.get("speed") == (10.0 if k == 0 else 0.0)   # after reset: the start value
            inst.set({"speed": 10.0})
            inst.exit_initialization()
            for _ in range(20):
                inst.do_step(0.005)
            assert abs(inst.time - 0.1) < 1e-15          # the sum of the steps
            runs.append(port.read().copy())
            inst.reset()
            assert inst.time == 0.0
        assert np.array_equal(runs[0], runs[1]) and abs(runs[0][0] - 1.0) < 1e-12
        assert inst.function("fmi2DoStep") is inst.function("fmi2DoStep")
        assert inst.component
