"""A simulated pneumatic plant behind the firmware's HAL (host only, CPython).

The firmware's own ``iabfw.hal`` classes (channels, manifolds) run unchanged; only the devices
at the bottom are simulated here: a proportional regulator per channel, a pressure sensor per
channel and, per channel, a manifold of a normally-open exhaust valve plus a normally-closed
supply valve (``drivers.NormallyOpenVent``'s contract).

Physics of channel i (gauge pressure p, Pa), integrated in sub-steps of at most 0.5 ms:

    dp/dt = s * clip((u - p) / tau_r, -F, F) * [u > p or relieving] - e * p / tau_v

where u = min(regulator command, supply), s = 1 if the supply valve is open (energised) else 0
for inflow (a relieving regulator still exhausts when u < p), F the regulator's flow (slew)
limit, e = 1 if the exhaust valve is open (de-energised). A relief valve clamps p at
``relief_pa``. Faults: ``stuck`` freezes a regulator's command (the manifold still vents, because
venting also cuts the supply), ``sensor`` makes a sensor read None, ``leak`` adds an exhaust of
``leak_tau_s``. The sensor adds seeded Gaussian noise.
"""

from __future__ import annotations

import math
import random

from iabfw.hal import Hal, ProportionalChannel, SolenoidPairChannel


class Plant:
    """The simulated pneumatics of ``channels`` bladders."""

    def __init__(
        self,
        channels: int,
        *,
        supply_pa: float = 150_000.0,
        relief_pa: float = 125_000.0,
        time_constant_s: float = 0.05,
        vent_time_constant_s: float = 0.03,
        max_flow_pa_s: float = 400_000.0,
        noise_pa: float = 20.0,
        seed: int = 0,
        fill_time_constant_s: float = 0.5,  # a solenoid pair with a flow restrictor
    ):
        self.n = channels
        self.p = [0.0] * channels
        self.u = [0.0] * channels  # regulator commands, Pa
        self.supply_open = [False] * channels
        self.exhaust_open = [True] * channels
        self.fill_on = [False] * channels  # solenoid pairs
        self.pair_exhaust_on = [False] * channels
        self.regulated = [True] * channels  # False: a solenoid pair, no regulator
        self.stuck = [False] * channels
        self.sensor_failed = [False] * channels
        self.leak_tau = [math.inf] * channels
        self.supply = supply_pa
        self.relief = relief_pa
        self.tau_r = time_constant_s
        self.tau_v = vent_time_constant_s
        self.tau_f = fill_time_constant_s
        self.flow = max_flow_pa_s
        self.noise = noise_pa
        self._rng = random.Random(seed)
        self.t: float | None = None

    def reset(self) -> None:
        """Power-on reset of the controller: every coil de-energised (vented), commands zero."""
        for i in range(self.n):
            self.supply_open[i] = False
            self.exhaust_open[i] = True
            self.fill_on[i] = False
            self.pair_exhaust_on[i] = False
            if not self.stuck[i]:
                self.u[i] = 0.0

    def advance(self, t: float) -> None:
        if self.t is None:
            self.t = t
            return
        dt = t - self.t
        if dt <= 0:
            return
        self.t = t
        steps = max(1, math.ceil(dt / 0.0005))
        h = dt / steps
        for i in range(self.n):
            p = self.p[i]
            u = min(self.u[i], self.supply)
            for _ in range(steps):
                dp = 0.0
                if self.regulated[i]:
                    reg = (u - p) / self.tau_r
                    reg = max(-self.flow, min(self.flow, reg))
                    if reg < 0 or self.supply_open[i]:
                        dp += reg
                if self.fill_on[i] and self.supply_open[i]:
                    dp += (self.supply - p) / self.tau_f
                if self.pair_exhaust_on[i]:
                    dp -= p / self.tau_f
                if self.exhaust_open[i]:
                    dp -= p / self.tau_v
                dp -= p / self.leak_tau[i]
                p = min(self.relief, p + h * dp)
            self.p[i] = p

    def measured(self, i: int) -> float | None:
        if self.sensor_failed[i]:
            return None
        return self.p[i] + (self._rng.gauss(0.0, self.noise) if self.noise > 0 else 0.0)


class SimRegulator:
    def __init__(self, plant: Plant, i: int):
        self.plant, self.i = plant, i

    def set_pa(self, p: float) -> None:
        if not self.plant.stuck[self.i]:
            self.plant.u[self.i] = float(p)

    def zero(self) -> None:
        self.set_pa(0.0)


class SimSensor:
    def __init__(self, plant: Plant, i: int):
        self.plant, self.i = plant, i

    def read_pa(self) -> float | None:
        return self.plant.measured(self.i)


class SimManifold:
    """Exhaust (NO) and supply (NC) valves of one channel, as ``drivers.NormallyOpenVent``."""

    def __init__(self, plant: Plant, i: int):
        self.plant, self.i = plant, i

    def open(self) -> None:
        self.plant.exhaust_open[self.i] = True
        self.plant.supply_open[self.i] = False

    def close(self) -> None:
        self.plant.supply_open[self.i] = True
        self.plant.exhaust_open[self.i] = False

    def is_open(self) -> bool:
        return self.plant.exhaust_open[self.i]


class SimPair:
    def __init__(self, plant: Plant, i: int):
        self.plant, self.i = plant, i
        plant.regulated[i] = False

    def fill(self, on: bool) -> None:
        self.plant.fill_on[self.i] = bool(on) and not self.plant.stuck[self.i]

    def exhaust(self, on: bool) -> None:
        self.plant.pair_exhaust_on[self.i] = bool(on)


def make_hal(plant: Plant, kind: str = "proportional") -> Hal:
    """The firmware's HAL over simulated devices: ``proportional`` regulators or solenoid ``pair``s."""
    chans: list = []
    for i in range(plant.n):
        if kind == "proportional":
            chans.append(ProportionalChannel(SimRegulator(plant, i), SimSensor(plant, i), i))
        elif kind == "pair":
            plant.regulated[i] = False
            chans.append(SolenoidPairChannel(SimPair(plant, i), SimSensor(plant, i), i))
        else:
            raise ValueError(f"unknown channel kind {kind!r} (expected proportional or pair)")
    return Hal(chans, [SimManifold(plant, i) for i in range(plant.n)])
