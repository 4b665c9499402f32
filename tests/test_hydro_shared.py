"""A scenario's ``[hydrodynamics]`` reaches both the simulator and the controller's M11.

The controller's base inertia M11 (thesis eq. 3.6) holds the modules' added mass, which
depends on the water density rho and the axial added-mass fraction k; the simulator puts
the same added mass into its MuJoCo bodies. A scenario that changes rho or k must change
both, or the controller models another plant than the one simulated.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from usm_qp.control.added_mass import BaseInertia
from usm_qp.kinematics.mujoco_convert import velocity_map
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario
from usm_qp.scenarios.runner import (
    build_controller,
    build_simulator,
    initial_configuration,
    load_robot,
)

RHO, AXIAL = 1000.0, 0.3  # neither is the default (1026, 0.1)


def _without_axial(inertia: BaseInertia, q: np.ndarray) -> np.ndarray:
    """M11 without the explicit axial correction (what MuJoCo's bodies hold)."""
    saved = inertia.axial.copy()
    inertia.axial[:] = 0.0
    try:
        return inertia.matrix(q)
    finally:
        inertia.axial[:] = saved


@pytest.mark.filterwarnings("ignore:.*not neutrally buoyant")  # rho = 1000
@pytest.mark.parametrize("name", ["station_keeping", "pf_waypoints_cc_on", "ca_single_ta"])
def test_scenario_water_reaches_controller_and_simulator(name, rng):
    scenario = load_scenario(TASKS_DIR / f"{name}.toml", sets=(
        f"hydrodynamics.rho={RHO}", f"hydrodynamics.axial_added_mass={AXIAL}"))
    robot = load_robot(scenario)
    q0 = initial_configuration(robot, scenario)
    sim = build_simulator(robot, scenario)
    inertia = build_controller(robot, scenario, q0).matrices.inertia

    # the axial correction c_i = k rho V_i - rho pi r_i^2 l_i, from the modules directly
    expected = [AXIAL * RHO * m.volume - RHO * np.pi * m.radius**2 * m.length
                for m in robot.modules]
    np.testing.assert_allclose(inertia.axial, expected, rtol=1e-12)

    default = BaseInertia(robot)
    for _ in range(2):
        q = robot.random_configuration(rng)
        M11 = inertia.matrix(q)
        assert np.abs(M11 - default.matrix(q)).max() > 1.0  # [kg]: the change got through
        sim.reset(q)  # the simulator's bodies: MuJoCo's mass matrix in zeta coordinates
        M = np.zeros((sim.model.nv, sim.model.nv))
        mujoco.mj_fullM(sim.model, sim.data, M)
        S = velocity_map(q)
        rigid = _without_axial(inertia, q)
        np.testing.assert_allclose((S.T @ M @ S)[:6, :6], rigid, atol=1e-6 * np.abs(rigid).max())
