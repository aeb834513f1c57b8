"""The fixed-step master: a truck FMU on a road (road FMU or Python function), Gauss-Seidel.

Order within one communication step ``[t, t + h]`` (the same at every step):

1. read the truck's wheel positions ``wheel[i].x`` (outputs at ``t``);
2. the road gives the elevation ``z`` and slope ``dz/dx`` under every wheel at those
   positions (the road FMU's outputs after setting its inputs ``wheel[i].x``);
3. extra FMUs (e.g. a bridge) add their contributions to the elevations (connections);
4. set the truck's inputs ``wheel[i].zRoad = z``, ``speed = v(t)`` and, if the truck can
   interpolate inputs, their first derivatives ``dv/dt`` and ``dz/dt``: by default the secant
   ``(z(x + v h) - z(x)) / h`` from a second road evaluation at the positions the wheels reach
   at the end of the step (exact at both ends of the step; ``rate="slope"`` uses the road's
   slope times the speed instead, which is off inside a step that crosses a kink of a sampled
   profile);
5. ``fmi2DoStep`` on every FMU; record the outputs at ``t + h``.

At ``t = 0`` the truck is initialized on the road heights under its wheels, so it starts in
static equilibrium.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import FMU_DIR
from .fmu import FMUError, FMUInstance

RoadFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def fmu_path(name: str | Path) -> Path:
    """A truck or road FMU by model name (``HS20_44``) or by path."""
    p = Path(name)
    if p.suffix == ".fmu":
        return p
    return FMU_DIR / f"{name}.fmu"


def wheel_count(inst: FMUInstance) -> int:
    n = 0
    while f"wheel[{n + 1}].zRoad" in inst.vars:
        n += 1
    if n == 0:
        raise ValueError(f"{inst.path.name} is not a truck FMU: it has no wheel[1].zRoad input")
    return n


class Speed:
    """Speed in m/s: a constant, or a table of (time s, speed m/s) interpolated linearly."""

    def __init__(self, speed):
        if np.isscalar(speed):
            self.t, self.v = np.array([0.0]), np.array([float(speed)])
        else:
            t, v = (np.asarray(a, float) for a in speed)
            if t.ndim != 1 or t.shape != v.shape or len(t) < 1 or np.any(np.diff(t) <= 0):
                raise ValueError("speed table: times must increase strictly, one speed per time")
            self.t, self.v = t, v
        if not np.all(np.isfinite(self.v)):
            raise ValueError("speed must be finite")

        self.constant = float(self.v[0]) if len(self.v) == 1 else None

    def __call__(self, t: float) -> float:
        if self.constant is not None:
            return self.constant
        return float(np.interp(t, self.t, self.v))


@dataclass
class Result:
    t: np.ndarray
    names: list[str]
    data: np.ndarray                                     # (n_steps + 1, n_names)
    static: dict[str, float] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"{name!r} was not recorded; recorded: {', '.join(self.names)}") from None


def default_outputs(n_wheels: int) -> list[str]:
    out = []
    for q in ("tireForce", "suspensionForce"):
        out += [f"wheel[{i}].{q}" for i in range(1, n_wheels + 1)]
        out += [f"axle[{j}].{q}" for j in range(1, n_wheels // 2 + 1)]
    return out


def run(truck: str | Path, road: RoadFunction | FMUInstance, speed, t_end: float,
        dt: float = 0.005, params: dict | None = None, outputs: list[str] | None = None,
        interpolate: bool = True, truck_instance: FMUInstance | None = None,
        rate: str = "secant") -> Result:
    """Run one truck on one road at a fixed communication step ``dt`` up to ``t_end``.

    ``road`` is a road FMU instance (initialized by the caller) or a function of the wheel
    positions returning ``(z, dz/dx)`` arrays. ``interpolate``: pass input derivatives to the
    truck (when it can interpolate inputs), so the road is linear in time inside a step.
    """
    if rate not in ("secant", "slope"):
        raise ValueError(f"rate must be 'secant' or 'slope', got {rate!r}")
    if not (dt > 0) or not np.isfinite(dt):
        raise ValueError(f"communication step must be > 0, got {dt}")
    if not (t_end > 0) or not np.isfinite(t_end):
        raise ValueError(f"run time must be > 0, got {t_end}")
    speed = speed if isinstance(speed, Speed) else Speed(speed)
    own = truck_instance is None
    inst = truck_instance or FMUInstance(fmu_path(truck), "truck", params)
    try:
        nw = wheel_count(inst)
        names = outputs or default_outputs(nw)
        nr = len(names)
        # one call per direction per step: outputs recorded + wheel positions; road + speed
        out_port = inst.real_port(names + [f"wheel[{i}].x" for i in range(1, nw + 1)])
        in_port = inst.real_port([f"wheel[{i}].zRoad" for i in range(1, nw + 1)] + ["speed"])
        interpolate = interpolate and inst.md.coSimulation.canInterpolateInputs
        if isinstance(road, FMUInstance):
            rx = road.real_port([f"wheel[{i}].x" for i in range(1, nw + 1)])
            rz = road.real_port([f"wheel[{i}].z" for i in range(1, nw + 1)] +
                                [f"wheel[{i}].dzdx" for i in range(1, nw + 1)])

            def road_at(x):
                rx.write(x)
                zs = rz.read()
                return zs[:nw].copy(), zs[nw:].copy()
        else:
            road_at = road

        n_steps = int(round(t_end / dt))
        t = np.arange(n_steps + 1) * dt
        data = np.empty((n_steps + 1, nr))
        inputs = np.empty(nw + 1)
        rates = np.empty(nw + 1)

        # initialization: equilibrium on the road under the wheels
        inst.setup_experiment(0.0)
        inst.enter_initialization()
        vals = out_port.read()
        inputs[:nw], _ = road_at(vals[nr:].copy())
        inputs[nw] = speed(0.0)
        in_port.write(inputs)
        inst.exit_initialization()
        static = {}
        for n in names:
            if n + "Static" in inst.vars:
                static[n] = inst.get(n + "Static")
        vals = out_port.read()
        data[0] = vals[:nr]

        for k in range(n_steps):
            tk = t[k]
            x = vals[nr:].copy()
            z, slope = road_at(x)
            v = speed(tk)
            inputs[:nw], inputs[nw] = z, v
            in_port.write(inputs)
            if interpolate:
                v_end = speed(tk + dt)
                if rate == "secant":
                    z_end, _ = road_at(x + 0.5 * (v + v_end) * dt)
                    rates[:nw] = (z_end - z) / dt
                else:
                    rates[:nw] = slope * v
                rates[nw] = (v_end - v) / dt
                in_port.write_derivatives(rates)
            if isinstance(road, FMUInstance):
                road.do_step(dt)
            inst.do_step(dt)
            vals = out_port.read()
            data[k + 1] = vals[:nr]
        return Result(t, names, data, static)
    finally:
        if own:
            inst.terminate()


__all__ = ["run", "Result", "Speed", "fmu_path", "wheel_count", "FMUError"]
