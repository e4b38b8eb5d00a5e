"""The MPC over the pneumatic chain: its chain model is the simulator's, and it corrects a step
through 5 m lines at least as well as the per-step QP."""

from __future__ import annotations

import numpy as np
import pytest
from test_control_fixtures import ellipsoid_mechanism

from iabcli.control.closed_loop import Controller, TrackerModel, simulate_closed_loop
from iabcli.control.coupled import CoupledHead
from iabcli.control.mpc import DelayMpc
from iabcli.control.plant import build_plant
from iabcli.control.pneumatics import PneumaticParameters
from iabcli.control.schedule_qp import LIMIT_SKIN, ScheduleOptions
from iabcli.control.simulate import tracking_metrics


@pytest.fixture(scope="module")
def plant():
    return build_plant(ellipsoid_mechanism())


def test_chain_model_is_the_simulators_linear_chain(plant):
    """The MPC's discrete chain (exact zero-order hold) against the coupled head's pneumatic
    states integrated by its own exponential steps, head held still, a command step."""
    params = PneumaticParameters(gas_stiffness=False)
    mpc = DelayMpc(plant, params, ScheduleOptions(rate_hz=50.0))
    head = CoupledHead(plant, params, 0.02)
    x = head.initial_state()
    z = plant.operating_pressures_pa + 5e3
    s = mpc.state.copy()
    for _ in range(15):
        x[12:] = x[12:] + (head._refresh(0.0, x).phi1_h @ head.rhs(0.0, x, z))[12:]
        s = mpc.phi @ s + mpc.gam @ z[mpc.idx]
    assert np.allclose(s[mpc.out_rows], x[head.bladder_rows], rtol=0, atol=1.0)  # Pa


def test_mpc_corrects_a_step_through_the_line_at_least_as_well_as_the_qp(plant):
    t = np.array([0.0, 0.5, 2.5])
    target = np.r_[0.4e-3, 0.0, -0.3e-3, 0.0, np.radians(0.25), 0.0]
    pose = np.vstack([np.zeros(6), target, target])
    tr = TrackerModel(rate_hz=15.0, latency_s=0.15, noise_m=0.05e-3, noise_rad=np.radians(0.02))
    runs = {}
    for kind in Controller:
        cl = simulate_closed_loop(
            plant,
            t,
            pose,
            ScheduleOptions(rate_hz=50.0),
            tr,
            0.15,
            pneumatics=PneumaticParameters(),
            controller=kind,
        )
        sim = cl.simulation
        runs[kind] = tracking_metrics(sim.t_s, sim.pose, t, pose)
    mpc, qp = runs[Controller.MPC], runs[Controller.QP]
    assert mpc.fraction_within >= qp.fraction_within - 0.01
    assert mpc.rms_error_mm <= 1.1 * qp.rms_error_mm
    assert mpc.fraction_within > 0.8


def test_mpc_keeps_every_command_within_the_skin_pressure_cap(plant):
    """The MPC caps each IAB's command like the schedule QP: at the skin limit, or at its hold
    where the hold already presses harder (here the limit sits 1 kPa above the softest hold)."""
    op = plant.operating_pressures_pa
    limit = float(op.min()) + 1e3
    mpc = DelayMpc(
        plant, PneumaticParameters(), ScheduleOptions(rate_hz=50.0, skin_pressure_max_pa=limit)
    )
    cap = np.maximum(limit, op)
    target = np.r_[0.0, 0.0, 1.5e-3, 0.0, 0.0, 0.0]  # needs more than the cap allows
    free = DelayMpc(plant, PneumaticParameters(), ScheduleOptions(rate_hz=50.0))
    worst, free_worst, skin = -np.inf, -np.inf, False
    for _ in range(60):
        r = mpc.step(np.tile(target, (mpc.h, 1)))
        worst = max(worst, float(np.max(r.command_pa - cap)))
        skin |= bool(r.limits & LIMIT_SKIN)
        free_worst = max(
            free_worst, float(np.max(free.step(np.tile(target, (mpc.h, 1))).command_pa - cap))
        )
    assert worst <= 1e-6 and skin
    assert free_worst > 1e3  # without the limit the same target asks for more
