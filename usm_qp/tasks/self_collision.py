"""Self-collision avoidance: keep non-adjacent modules apart (thesis 4.2.1 on the body itself).

The thesis keeps CAPs away from obstacles (eq. 4.16-4.20); a snake robot can also fold
into itself. :class:`SelfCollision` guards module pairs (chosen by
:class:`usm_qp.collision.ModulePairs`: every pair that is neither joint neighbours in
the kinematic tree nor within the safety distance when straight) with
the signed distance d between their capsules and its Jacobian
d_dot = n^T (J_p,a(p_a) - J_p,b(p_b)) zeta (both bodies move), in one of two forms:

* ``form="damper"`` (HQP): the velocity damper of every pair closer than the influence
  distance d_i, ``d_dot >= -xi (d - d_s) / (d_i - d_s)`` (INEQUALITY rows, as
  :class:`~usm_qp.tasks.collision_avoidance.VelocityDamper` for obstacles);
* ``form="switched"`` (SRMTP): the thesis' switched CA task per pair with R_o = d_s:
  active once d < R_o (eq. 4.19), inactive once d >= R_o (eq. 4.20: a pair of modules
  has no goal direction v_d, so the rule reduces to the distance, as
  :class:`~usm_qp.tasks.collision_avoidance.CollisionAvoidance` without a goal, so the
  pair's row is present exactly while d < R_o); an active pair is the EQUALITY row
  ``d_dot = K (R_o - d)`` (eq. 4.18 with eq. 3.4), an inactive one gives no row. Being
  switched on only inside R_o, a pair dips below d_s by about one tick's approach.

Both forms use one feedback gain K = xi / (d_i - d_s) [1/s]: the damper bounds
d_dot >= -K (d - d_s), the switched task sets d_dot = -K (d - d_s), so ``gain`` means
the same in either.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from usm_qp.checks import as_choice, as_float, as_name
from usm_qp.collision.self_pairs import ModulePairs
from usm_qp.errors import StateError, TaskError
from usm_qp.kinematics import KinematicState, Robot
from usm_qp.tasks.base import Task, TaskKind, TaskRows

FORMS = ("damper", "switched")


class SelfCollision(Task):
    """Self-collision avoidance between module pairs (velocity damper or switched task).

    ``safety`` d_s [m]: the distance a pair keeps (R_o of the switched form);
    ``influence`` d_i [m] (> d_s): pairs closer than this are queried and, in the damper
    form, constrained; ``gain`` xi [m/s]: the damper's approach speed at d_i, K = xi /
    (d_i - d_s) [1/s] the feedback gain of both forms; ``form``: "damper" (INEQUALITY
    rows, HQP) or "switched" (EQUALITY rows while active, eq. 4.19-4.20, SRMTP); ``pairs``:
    None for every guarded pair (:class:`~usm_qp.collision.ModulePairs`) or a list of
    (module, module) names. ``info`` of the rows: ``distances`` (the
    :class:`~usm_qp.collision.SelfDistances` within d_i), ``minimum`` (the smallest d
    among them, inf when none), ``active`` (switched: a mask over those rows);
    :attr:`active_pairs` names the active pairs.
    """

    def __init__(self, robot: Robot, safety: float = 0.05, influence: float = 0.3,
                 gain: float = 0.5, form: str = "damper",
                 pairs: Sequence[tuple[str, str]] | None = None,
                 name: str = "self_collision"):
        name = as_name(name, "SelfCollision: name", error=TaskError)
        what = f"task {name!r}:"
        self.form = as_choice(form, f"{what} form", FORMS, error=TaskError)
        super().__init__(name, TaskKind.INEQUALITY if self.form == "damper"
                         else TaskKind.EQUALITY)
        self.safety = as_float(safety, f"{what} safety", ge=0.0, error=TaskError)
        self.influence = as_float(influence, f"{what} influence", gt=0.0, error=TaskError)
        if self.safety >= self.influence:  # either may be the one to change
            raise TaskError(f"{what} influence must be > {self.safety:g} (the safety "
                            f"distance d_s [m]), got {self.influence:g}")
        self.gain = as_float(gain, f"{what} gain", gt=0.0, error=TaskError)
        self.pairs = ModulePairs(robot, pairs, safety=self.safety, error=TaskError, what=what)
        self.robot = robot
        self._last = None  # (distances, active mask) of the last switched rows
        self._none = (np.zeros((0, robot.nv)), np.zeros(0))  # no rows (read-only use)
        self._query = (None, None, None)  # (state, its q, distances) of the last query

    @property
    def feedback_gain(self) -> float:
        """K = xi / (d_i - d_s) [1/s], the slope of both forms."""
        return self.gain / (self.influence - self.safety)

    @property
    def active_pairs(self) -> tuple[tuple[str, str], ...]:
        """The pairs whose switched task was active at the last :meth:`rows` (always
        empty in the damper form)."""
        if self._last is None:
            return ()
        D, on = self._last
        return tuple(p for p, active in zip(D.pairs, on.tolist(), strict=True) if active)

    def reset(self) -> None:
        """Forget the last activation (start of a new run)."""
        self._last = None

    def distances(self, state: KinematicState):
        """The pairs closer than d_i at ``state`` (:meth:`ModulePairs.query`), queried once
        per state update (a KinematicState gets a new ``q`` at each), so an owner can run
        the query first and time it; :meth:`rows` reads the same result."""
        if getattr(state, "robot", None) is not self.robot:
            raise StateError(f"task {self.name!r}: state must be a KinematicState of the "
                             "robot this task was built for (robot.state(q))")
        last_state, last_q, D = self._query
        if state is not last_state or state.q is not last_q:
            D = self.pairs.query(state, self.influence)
            self._query = (state, state.q, D)
        return D

    def rows(self, state: KinematicState) -> TaskRows:
        """The damper rows ``-J_d zeta <= K (d - d_s)`` of the pairs closer than d_i, or
        the switched form's ``J_d zeta = K (d_s - d)`` of its active pairs.

        ``info``: ``distances`` (the :class:`~usm_qp.collision.SelfDistances` within d_i),
        ``minimum`` (their smallest d, inf when none) and, switched, ``active`` (a mask
        over those distances' rows).
        """
        D = self.distances(state)
        d = D.distance
        info = {"distances": D, "minimum": float(d.min()) if len(d) else np.inf}
        if self.form == "switched":
            # eq. 4.19: on at d < R_o; eq. 4.20 without a goal direction: off at d >= R_o
            # (pairs beyond d_i are at d >= R_o: off)
            on = d < self.safety
            self._last = (D, on)
            info["active"] = on
            if not on.any():
                return self._empty(info)
            v = self.feedback_gain * (self.safety - d[on])  # eq. 4.18 with eq. 3.4
            return TaskRows(self.name, D.J[on], v, v, self.kind, info)
        if not len(d):
            return self._empty(info)
        return TaskRows(self.name, -D.J, np.full(len(d), -np.inf),
                        self.feedback_gain * (d - self.safety), self.kind, info)

    def _empty(self, info: dict) -> TaskRows:
        """Zero rows (inactive this tick), on shared empty arrays."""
        J, b = self._none
        return TaskRows(self.name, J, b, b, self.kind, info)
