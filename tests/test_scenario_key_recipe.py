"""docs/architecture.md, "Add a scenario key", on the keys that recipe added: the
self-collision keys of ``[avoidance]``.

The keys were declared once, as fields of the controller's ``AvoidanceParams``; so they
are keys of the table with their bounds and the check across them, listed in the
generated reference, and read by the controller, which adds the self-collision task to
its top level (damper form under the HQP, switched form under SRMTP). The resolved zeta
then honours the task: checked against finite differences of the module-pair distances.
"""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

from usm_qp.errors import ConfigError
from usm_qp.paths import ROBOTS_DIR, TASKS_DIR
from usm_qp.scenarios.loading import load_scenario, schema_markdown
from usm_qp.scenarios.runner import build_controller, initial_configuration, load_robot
from usm_qp.tasks.self_collision import SelfCollision

KEYS = "self_collision = true\nself_safety = 0.40\nself_influence = 0.6\nself_gain = 0.2\n"


def _scenario(tmp_path, extra: str, resolution: str = "hqp"):
    (tmp_path / "tasks").mkdir(exist_ok=True)
    if not (tmp_path / "robots").exists():
        (tmp_path / "robots").symlink_to(ROBOTS_DIR, target_is_directory=True)
    text = (TASKS_DIR / "ca_single_tb.toml").read_text().replace(
        "[avoidance]\n", "[avoidance]\n" + extra).replace('resolution = "srmtp"',
                                                          f'resolution = "{resolution}"')
    path = tmp_path / "tasks" / "case.toml"
    path.write_text(text)
    return path


def _controller(path):
    scenario = load_scenario(path)
    robot = load_robot(scenario)
    return scenario, robot, build_controller(robot, scenario,
                                             initial_configuration(robot, scenario))


@pytest.mark.parametrize(("resolution", "form"), [("hqp", "damper"), ("srmtp", "switched")])
def test_the_keys_reach_the_controllers_top_level(tmp_path, resolution, form):
    scenario, _, ctl = _controller(_scenario(tmp_path, KEYS, resolution))
    assert (scenario.avoidance.self_safety, scenario.avoidance.self_influence) == (0.4, 0.6)
    top = ctl.stack.levels[0]
    tasks = [t for t in top if isinstance(t, SelfCollision)]
    assert len(tasks) == 1 and tasks[0].form == form
    assert (tasks[0].safety, tasks[0].influence, tasks[0].gain) == (0.4, 0.6, 0.2)
    _, _, plain = _controller(_scenario(tmp_path, "", resolution))
    assert not any(isinstance(t, SelfCollision) for t in plain.stack.levels[0])


def test_the_keys_are_checked_and_documented(tmp_path):
    with pytest.raises(ConfigError, match=r"case\.toml:\d+: \[avoidance\] self_safety: "
                                          r"input should be greater than or equal to 0"):
        load_scenario(_scenario(tmp_path, "self_safety = -1.0\n"))
    with pytest.raises(ConfigError, match=r"\[avoidance\] self_influence: 0.3 m must exceed "
                                          r"self_safety = 0.5 m"):
        load_scenario(_scenario(tmp_path, "self_safety = 0.5\n"))
    text = schema_markdown()
    for key in ("self_collision", "self_safety", "self_influence", "self_gain"):
        assert re.search(rf"\| `{key}` \| \w+ \| `[\w.]+` \| \S", text), key


def test_the_hqp_zeta_honours_the_self_collision_damper(tmp_path):
    """d_dot >= -K (d - d_s) for every guarded pair within d_i, d_dot by central finite
    differences of the Coal distances along the resolved zeta."""
    _, robot, ctl = _controller(_scenario(tmp_path, KEYS, "hqp"))
    task = next(t for t in ctl.stack.levels[0] if isinstance(t, SelfCollision))
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(5):
        q = robot.neutral()
        q[:3] = [0.0, 0.0, 0.0]
        q[7:] = rng.uniform(0.7 * robot.joint_lower, 0.7 * robot.joint_upper)
        zeta = ctl.reference(robot.state(q), 0.0, 0.01)
        D = task.pairs.distances(robot.state(q), task.influence)
        eps = 1e-6

        def distances(step, D=D, q=q, zeta=zeta):
            moved = robot.state(pin.integrate(robot.model, q, step * zeta))
            after = task.pairs.distances(moved, np.inf)
            index = {(a, b): d for a, b, d in zip(after.first, after.second, after.distance,
                                                   strict=True)}
            return np.array([index[(a, b)] for a, b in zip(D.first, D.second, strict=True)])

        d_dot = (distances(eps) - distances(-eps)) / (2 * eps)
        bound = -task.feedback_gain * (D.distance - task.safety)
        assert np.all(d_dot >= bound - 1e-6), (d_dot - bound).min()
        checked += len(D)
    assert checked > 0
