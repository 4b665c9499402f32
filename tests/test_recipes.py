"""The recipes of docs/architecture.md, done exactly as written: add a task, a resolution,
a QP back-end; each checked against an independent computation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import proxsuite
import pytest

from usm_qp.checks import as_float
from usm_qp.errors import ResolutionError, TaskError
from usm_qp.resolutions import HQP, Fallback, Resolution
from usm_qp.solvers import BACKENDS, available_solvers, register_backend
from usm_qp.stack import Stack
from usm_qp.tasks import (
    FeedbackTask,
    FramePosition,
    JointPosture,
    LinearInequality,
    LinearTask,
)


class Depth(FeedbackTask):
    """z of a frame in the world [m] (depth is -z), desired -depth (thesis eq. 3.4)."""

    def __init__(self, robot, frame: str, depth: float, gain: float = 1.0):
        super().__init__(f"depth[{frame}]", dim=1, gain=gain, desired=[-depth])
        self.frame = robot.frame_id(frame)  # FrameNotFound on a bad name

    def value(self, state):
        return state.data.oMf[self.frame].translation[2:3].copy()

    def jacobian(self, state):
        return state.frame_jacobian(self.frame, "world")[2:3]


class DampedLeastSquares(Resolution):
    """zeta = J^T (J J^T + lambda^2 I)^-1 v over every equality row (thesis eq. 3.3)."""

    name = "dls"

    def __init__(self, damping: float = 1e-3):
        super().__init__()
        self.damping = as_float(damping, "DampedLeastSquares: damping", ge=0.0,
                                error=ResolutionError)

    def _solve(self, rows, recover):
        J, v = rows.J[rows.equality], rows.lower[rows.equality]
        zeta = J.T @ np.linalg.solve(J @ J.T + self.damping**2 * np.eye(len(v)), v)

        def reports():  # built only when Solution.levels is read
            ranks = [np.linalg.matrix_rank(level.J) if level.dim else 0 for level in rows]
            return self._reports(rows, zeta, ranks, [0.0] * len(rows))

        return zeta, reports, {}, ()


def proxqp_once(problem, initvals, **options):
    """proxsuite's one-shot dense solve; None when it finds no solution."""
    result = proxsuite.proxqp.dense.solve(
        problem.H, problem.c, problem.A, problem.b, problem.G, None, problem.h,
        eps_abs=1e-9, eps_rel=0.0, rho=1e-9, check_duality_gap=True,
        eps_duality_gap_abs=1e-9, eps_duality_gap_rel=0.0)
    solved = result.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    return result.x if solved else None


def test_add_a_task(robot, rng):
    """The new task's Jacobian matches finite differences on the manifold, its rows are
    eq. 3.4, it is validated like every task, and a stack with it is solved."""
    q = robot.random_configuration(rng, margin=0.2)
    state = robot.state(q)
    task = Depth(robot, "end_effector", depth=2.0, gain=0.5)
    zeta, h = rng.normal(size=robot.nv), 1e-6
    plus = robot.state(pin.integrate(robot.model, q, h * zeta))
    minus = robot.state(pin.integrate(robot.model, q, -h * zeta))
    fd = (task.value(plus) - task.value(minus)) / (2 * h)
    np.testing.assert_allclose(task.jacobian(state) @ zeta, fd, atol=1e-7)
    rows = task.rows(state)
    np.testing.assert_allclose(rows.lower, 0.5 * (-2.0 - state.position("end_effector")[2]))
    sol = HQP().solve(Stack([task, JointPosture(robot, gain=0.1)]), state)
    np.testing.assert_allclose(rows.J @ sol.zeta, rows.target, atol=1e-8)
    with pytest.raises(TaskError, match="gain"):
        Depth(robot, "end_effector", 2.0, gain=-1.0)


def test_add_a_resolution(robot, rng):
    """The new resolution equals the damped least squares computed with numpy, reports
    every level, counts its ticks and can end a Fallback chain."""
    rng = np.random.default_rng(3)
    stack = Stack([LinearTask(rng.normal(size=(3, 14)), rng.normal(size=3), name="a"),
                   LinearTask(rng.normal(size=(4, 14)), rng.normal(size=4), name="b")])
    dls = DampedLeastSquares(damping=0.1)
    sol = dls.solve(stack, None)
    J = np.vstack([t.J for level in stack.levels for t in level])
    v = np.concatenate([t.v for level in stack.levels for t in level])
    expected = np.linalg.lstsq(np.vstack([J, 0.1 * np.eye(14)]),
                               np.concatenate([v, np.zeros(14)]), rcond=None)[0]
    np.testing.assert_allclose(sol.zeta, expected, atol=1e-10)
    assert [lv.rank for lv in sol.levels] == [3, 4]
    assert dls.diagnostics()["ticks"] == 1 and dls.diagnostics()["resolution"] == "dls"
    chain = Fallback([HQP(solver="daqp"), DampedLeastSquares()])
    assert chain.solve(stack, None).info["solved_by"] == "daqp"
    with pytest.raises(ResolutionError, match="damping"):
        DampedLeastSquares(damping=-1.0)


def test_add_a_qp_backend(robot, rng, monkeypatch):
    """The registered function is a back-end by name; the HQP with it reaches the same
    answer as with the built-in proxqp on a stack whose inequality rows bind."""
    monkeypatch.setitem(BACKENDS, "proxqp_once", BACKENDS["proxqp"])  # restored after
    register_backend("proxqp_once", proxqp_once)
    assert "proxqp_once" in available_solvers()
    state = robot.state(robot.random_configuration(rng, margin=0.2))
    target = state.position("end_effector") + [0.5, 0.2, 0.0]
    J = state.jacobian("end_effector", "world")[:1]
    stack = Stack([LinearInequality(J, [0.05], name="slow_x"),  # binds: x wants 0.5
                   FramePosition(robot, "end_effector", target), JointPosture(robot)])
    mine = HQP(solver="proxqp_once").solve(stack, state)
    builtin = HQP(solver="proxqp").solve(stack, state)
    assert not mine.degraded and mine.levels[0].active == (0,)
    np.testing.assert_allclose(mine.zeta, builtin.zeta, atol=1e-6)
