"""The simulated plant behind the firmware's HAL (firmware/iabfw_host/plant.py) against the
closed-form solutions of its linear regimes."""

import math
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path.append(str(REPO / "firmware"))

from iabfw_host.plant import Plant, make_hal  # noqa: E402


def run(plant, seconds, dt=0.002, t0=0.0):
    t = t0
    plant.advance(t)
    while t < t0 + seconds - 1e-12:
        t += dt
        plant.advance(t)
    return t


def test_regulator_step_is_a_first_order_lag():
    # no flow limit in play (small step): p(t) = u (1 - exp(-t / tau))
    for t_want in (0.025, 0.05, 0.15):
        p = Plant(1, noise_pa=0.0, max_flow_pa_s=1e9)
        p.supply_open[0], p.exhaust_open[0] = True, False
        p.u[0] = 20000.0
        t_end = run(p, t_want)
        # explicit Euler in 0.5 ms sub-steps: the error of exp(-t / tau) is ~ n (h / tau)^2 / 2
        n = round(t_end / 0.0005)
        err = 1.2 * n * (0.0005 / 0.05) ** 2 / 2 * math.exp(-t_end / 0.05) * 20000
        assert p.p[0] == pytest.approx(20000 * (1 - math.exp(-t_end / 0.05)), abs=err + 1e-6)


def test_flow_limit_gives_a_linear_ramp_then_the_lag():
    p = Plant(1, noise_pa=0.0, max_flow_pa_s=400_000.0)
    p.supply_open[0], p.exhaust_open[0] = True, False
    p.u[0] = 100000.0
    # |u - p| / tau > F while p < u - F tau = 80 kPa: dp/dt = F, p = F t
    t = run(p, 0.1)
    assert p.p[0] == pytest.approx(400_000.0 * t, rel=1e-3)


def test_vent_decays_exponentially_and_cuts_the_supply():
    p = Plant(1, noise_pa=0.0, max_flow_pa_s=1e9)
    p.p[0] = 50000.0
    p.u[0] = 0.0
    t = run(p, 0.06)
    # exhaust (tau_v 30 ms) and the relieving regulator (u = 0, tau 50 ms) in parallel:
    # p = p0 exp(-rate t); explicit Euler with n sub-steps of h: relative error ~ n (h rate)^2 / 2
    rate = 1 / 0.03 + 1 / 0.05
    n = round(t / 0.0005)
    bound = 1.2 * n * (0.0005 * rate) ** 2 / 2
    assert p.p[0] == pytest.approx(50000 * math.exp(-t * rate), rel=bound)
    q = Plant(1, noise_pa=0.0)
    q.p[0], q.u[0], q.stuck[0] = 50000.0, 50000.0, True  # stuck at 50 kPa: supply cut, so
    t = run(q, 0.06)  # only the exhaust acts; the regulator cannot refill
    assert q.p[0] < 50000 * math.exp(-t / 0.03) * 1.02


def test_relief_valve_and_sensor_faults():
    p = Plant(1, noise_pa=0.0, relief_pa=60000.0)
    p.supply_open[0], p.exhaust_open[0] = True, False
    p.u[0] = 150000.0
    run(p, 1.0)
    assert p.p[0] == pytest.approx(60000.0)
    p.sensor_failed[0] = True
    assert p.measured(0) is None


def test_sensor_noise_is_seeded_with_the_stated_sigma():
    a, b = Plant(1, noise_pa=20.0, seed=7), Plant(1, noise_pa=20.0, seed=7)
    xs = [a.measured(0) for _ in range(4000)]
    assert xs[:10] == [b.measured(0) for _ in range(10)]
    mean = sum(xs) / len(xs)
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (len(xs) - 1))
    assert abs(mean) < 4 * 20 / math.sqrt(4000) and sd == pytest.approx(20.0, rel=0.05)


def test_reset_vents_but_a_stuck_regulator_keeps_its_command():
    p = Plant(2, noise_pa=0.0)
    hal = make_hal(p)
    hal.drive([30000.0, 30000.0], [0.0, 0.0], 2, 2)
    p.stuck[1] = True
    p.reset()
    assert p.exhaust_open == [True, True] and p.supply_open == [False, False]
    assert p.u == [0.0, 30000.0]
    with pytest.raises(ValueError, match="unknown channel kind"):
        make_hal(p, "piston")
