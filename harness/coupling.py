"""Truck + road + bridge: the harness's master with the bridge FMU in the loop.

The bridge enters :func:`harness.master.run` through its road function (step 3 of the
master's order, "extra FMUs add their contributions to the elevations"), so the step loop,
the initialization and the recording are the master's own. Within one communication step
``[t, t + h]``, Gauss-Seidel (``order="gauss-seidel"``, the default):

1. the master reads the truck's ``wheel[i].x`` at ``t``;
2. the road FMU gives ``z`` under the wheels (and, for a road with a rate, the secant
   ``z(x + v h)`` for the input derivative, as the master does);
3. the bridge, already advanced to ``t``, gets ``wheel[i].x`` and ``wheel[i].force`` (the
   truck's ``tireForce`` at ``t``; the position derivative is the speed, the force is held)
   and gives ``wheel[i].zDeck`` for those positions;
4. the truck gets ``zRoad = z + zDeck``; the deck part is held over the step (no derivative);
5. the truck steps; the bridge steps to ``t + h`` with the inputs of 3 (it is stepped at the
   start of the next road call, which is the same thing: no value passes between the two
   FMUs in between), and its outputs are recorded at ``t + h``.

``order="jacobi"`` is libcosim's fixed-step order instead (every FMU steps with the values the
others had at the end of the previous step, no input derivatives): the truck sees the road
and the deck at the positions of one step earlier. A run in that order reproduces libcosim's
run of the same system (``tests/test_ssp_libcosim.py``).

At ``t = 0`` the truck, road and bridge are in initialization mode together: the positions
and forces go to the bridge, ``zDeck`` back to the truck, a few times (a fixed point), so a
truck parked on the deck starts in static equilibrium on it (with the bridge's
``staticStart``).

The dynamic amplification of the bridge is the maximum of the mid-span deflection (moment)
over the run divided by the static maximum: the truck's static wheel loads moved along the
static influence line of the beam (:func:`static_midspan`), or a crawl-speed run.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .cases import BUMP_LENGTH, Case
from .fmu import FMUInstance
from .master import Result, Speed, fmu_path, run, wheel_count

BRIDGE_OUTPUTS = ("midspan.deflection", "midspan.moment")
# the command's default: exact static beam + dynamic part of the modes (docs/bridge.md), so
# the moment's static part does not carry the 10-mode truncation (0.6 % low under a truck)
BRIDGE_DEFAULTS = {"staticCorrection": True}
INIT_ITERATIONS = 6
ORDERS = ("gauss-seidel", "jacobi")


class DeckRoad:
    """The road function handed to master.run: road FMU elevation + bridge deck displacement.

    Called once in initialization mode, then once at the start of every step (the master is
    run with ``rate="slope"``; a road with a rate returns the secant as its slope, so the
    master's ``slope * v`` is the secant rate)."""

    def __init__(self, truck: FMUInstance, road: FMUInstance, bridge: FMUInstance | None,
                 speed: Speed, dt: float, road_rate: str, order: str, interpolate: bool,
                 bridge_outputs=BRIDGE_OUTPUTS, n_steps: int = 0):
        nw = wheel_count(truck)
        wheels = range(1, nw + 1)
        self.truck_force = truck.real_port([f"wheel[{i}].tireForce" for i in wheels])
        self.truck_z = truck.real_port([f"wheel[{i}].zRoad" for i in wheels])
        self.road_x = road.real_port([f"wheel[{i}].x" for i in wheels])
        self.road_z = road.real_port([f"wheel[{i}].z" for i in wheels] + [f"wheel[{i}].dzdx" for i in wheels])
        self.nw, self.bridge, self.speed, self.dt = nw, bridge, speed, dt
        self.secant = road_rate == "secant"
        self.jacobi = order == "jacobi"
        self.interpolate = interpolate and not self.jacobi
        self.calls = 0
        self.previous_x = None
        if bridge is not None:
            self.bridge_x = bridge.real_port([f"wheel[{i}].x" for i in wheels])
            self.bridge_f = bridge.real_port([f"wheel[{i}].force" for i in wheels])
            self.bridge_z = bridge.real_port([f"wheel[{i}].zDeck" for i in wheels])
            self.bridge_rec = bridge.real_port(list(bridge_outputs))
            self.records = np.empty((n_steps + 1, len(bridge_outputs)))

    def road(self, x):
        self.road_x.write(x)
        zs = self.road_z.read()
        return zs[:self.nw].copy(), zs[self.nw:].copy()

    def deck(self, x):
        """Give the bridge the wheel positions ``x`` and the truck's tire forces now; returns
        zDeck under the wheels for those loads."""
        self.bridge_x.write(x)
        self.bridge_f.write(self.truck_force.read())
        if self.interpolate:
            self.bridge_x.write_derivatives(np.full(self.nw, self.speed(self.t)))
        return self.bridge_z.read().copy()

    @property
    def t(self) -> float:
        return max(self.calls - 1, 0) * self.dt

    def __call__(self, x):
        x = np.array(x, float)
        if self.calls == 0:
            out = self._initial(x)
        else:
            if self.calls > 1:
                self.step_bridge()
            seen = self.previous_x if self.jacobi else x
            z, slope = self.road(seen)
            if self.secant and self.interpolate:
                v = self.speed(self.t)
                if v > 0:
                    v_mean = 0.5 * (v + self.speed(self.t + self.dt))
                    slope = (self.road(seen + v_mean * self.dt)[0] - z) / (self.dt * v)
            if self.bridge is not None:
                # Jacobi: the deck as it was before the new loads (at the previous positions)
                before = self.bridge_z.read().copy() if self.jacobi else None
                zd = self.deck(x)
                z = z + (before if self.jacobi else zd)
            out = z, slope
        self.previous_x = x
        self.calls += 1
        return out

    def _initial(self, x):
        z, slope = self.road(x)
        if self.bridge is None:
            return z, slope
        zd = np.zeros(self.nw)
        for _ in range(INIT_ITERATIONS):      # truck forces -> deck -> truck, in init mode
            self.truck_z.write(z + zd)
            zd = self.deck(x)
        self.bridge.exit_initialization()
        self.records[0] = self.bridge_rec.read()
        return z + zd, slope

    def step_bridge(self):
        if self.bridge is not None:
            self.bridge.do_step(self.dt)
            self.records[self.calls - 1] = self.bridge_rec.read()


@dataclass
class CoupledResult:
    case: Case
    truck: Result                         # the truck's recorded outputs (master.Result)
    bridge_params: dict | None = None     # as set, with the FMU's values of span, EI, ...
    bridge: Result | None = None          # midspan.deflection, midspan.moment, ... at every step
    offsets: np.ndarray | None = None     # wheel[i].offset
    static_loads: np.ndarray | None = None  # wheel[i].tireForceStatic

    def static_midspan(self) -> tuple[float, float]:
        """Maxima of the static mid-span deflection and moment over the truck's positions."""
        p = self.bridge_params
        return static_midspan(p["span"], p["flexuralRigidity"], self.offsets, self.static_loads)

    def maxima(self) -> tuple[float, float]:
        return float(np.max(self.bridge["midspan.deflection"])), float(np.max(self.bridge["midspan.moment"]))

    def amplification(self, reference: tuple[float, float] | None = None) -> tuple[float, float]:
        """Dynamic amplification of the mid-span deflection and moment: maxima over this run
        divided by the reference maxima (default: the static influence line)."""
        ref = reference or self.static_midspan()
        w, m = self.maxima()
        return w / ref[0], m / ref[1]


def coupled_run(case: Case, bridge: dict | None = None, outputs: list[str] | None = None,
                order: str = "gauss-seidel", interpolate: bool = True,
                bridge_outputs=BRIDGE_OUTPUTS) -> CoupledResult:
    """Run a case (truck FMU, road FMU) with the bridge FMU in the loop (``bridge``: its
    parameters, ``{}`` for the defaults; ``None``: no bridge, the road alone).

    ``interpolate=False`` holds every input over each step (no derivatives to the truck or the
    bridge); ``order="jacobi"`` is libcosim's order (see the module's docstring)."""
    if order not in ORDERS:
        raise ValueError(f"order must be one of {', '.join(ORDERS)}, got {order!r}")
    speed = Speed(tuple(zip(*case.speed_table))) if getattr(case, "speed_table", ()) else Speed(case.speed)
    n_steps = int(round(case.t_end / case.dt))
    if bridge is not None:   # the FMU checks its parameters when initialization ends: say why now
        with FMUInstance(fmu_path("Bridge"), "bridge", bridge) as probe:
            probe.initialize()
    road = FMUInstance(fmu_path("RoadProfile"), "road", case.road_params)
    br = FMUInstance(fmu_path("Bridge"), "bridge", bridge) if bridge is not None else None
    truck = FMUInstance(fmu_path(case.truck), "truck", {**case.truck_params, "startPosition": case.start_position})
    try:
        road.initialize()
        if br is not None:
            br.setup_experiment()
            br.enter_initialization()
        deck = DeckRoad(truck, road, br, speed, case.dt, case.road_rate, order, interpolate,
                        bridge_outputs, n_steps)
        res = run(case.truck, deck, speed, case.t_end, case.dt, outputs=outputs,
                  interpolate=interpolate and order == "gauss-seidel", truck_instance=truck, rate="slope")
        nw = deck.nw
        offsets = np.array([truck.get(f"wheel[{i}].offset") for i in range(1, nw + 1)])
        loads = np.array([truck.get(f"wheel[{i}].tireForceStatic") for i in range(1, nw + 1)])
        if br is None:
            return CoupledResult(case, res, offsets=offsets, static_loads=loads)
        deck.step_bridge()                     # the last step (the master stepped the truck)
        params = {**(bridge or {})}
        for name in ("span", "flexuralRigidity", "massPerLength", "dampingRatio", "startPosition",
                     "modes", "staticCorrection"):
            params[name] = br.get(name)
        params["f1"] = br.get("mode[1].omega") / (2 * math.pi)
        bres = Result(res.t, list(bridge_outputs), deck.records)
        return CoupledResult(case, res, params, bres, offsets, loads)
    finally:
        truck.terminate()
        if br is not None:
            br.terminate()
        road.terminate()


# ---- the static reference ------------------------------------------------------------------

def static_midspan(span: float, ei: float, offsets, loads, step: float = 0.01) -> tuple[float, float]:
    """Maxima over the truck's positions of the static mid-span deflection (downward) and
    sagging moment of the simply supported beam under the wheel loads: the influence lines
    ``a (3 L^2 - 4 a^2) / (48 EI)`` and ``a / 2`` per unit load, ``a = min(xi, L - xi)``.
    ``offsets``: wheel positions relative to wheel 1 (negative behind); the positions of
    wheel 1 are a grid of ``step`` plus every position that puts a wheel at mid-span (where
    the piecewise-linear moment peaks)."""
    offsets = np.asarray(offsets, float)
    loads = np.asarray(loads, float)
    s = np.arange(0.0, span - offsets.min() + step, step)
    s = np.concatenate([s, 0.5 * span - offsets])
    xi = s[:, None] + offsets[None, :]
    on = (xi >= 0.0) & (xi <= span)
    a = np.where(on, np.minimum(xi, span - xi), 0.0)
    w = (loads * a * (3 * span ** 2 - 4 * a ** 2)).sum(axis=1) / (48 * ei)
    m = (loads * a / 2).sum(axis=1)
    return float(w.max()), float(m.max())


# ---- a bridge crossing ------------------------------------------------------------------

def crossing(case: Case, offsets, approach: float, span: float, settle: float = 0.5,
             bump_at_joint: bool = True) -> tuple[Case, float]:
    """The case of a truck crossing a bridge whose left support is ``approach`` ahead of the
    front wheel: returns (case with the run time to the last axle's exit + ``settle``,
    bridge startPosition). A step bump is moved to end at the support (an approach joint)."""
    start = case.start_position + approach
    road = case.road_params
    if road.get("kind") == "stepBump" and bump_at_joint:
        road = {**road, "bumpPosition": start - road.get("bumpLength", BUMP_LENGTH)}
    distance = approach + span - float(np.min(offsets))
    t_end = distance / case.speed + settle if case.speed > 0 else case.t_end
    new = dataclasses.replace(case, road=tuple(sorted(road.items())), t_end=float(t_end))
    return new, start


__all__ = ["coupled_run", "CoupledResult", "DeckRoad", "static_midspan", "crossing",
           "BRIDGE_DEFAULTS", "BRIDGE_OUTPUTS", "ORDERS"]
