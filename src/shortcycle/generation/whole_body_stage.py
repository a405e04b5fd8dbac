"""Steps (c)(d) and (f)-(i) of Fig. 3: the whole body in the 20 ms cycle.

(c)(d) the CoM state at the start time from the whole body, eqs. (9)-(11);
(e') the torso from the preview CoM, eq. (12), divided by the CoM-to-torso ratio;
(f) the multibody ZMP of the generated motion over s + tp2;
(g) preview control on the ZMP error (0.7 s preview, zero initial state);
(h) the corrected torso;
(i) the multibody ZMP of the corrected 20 ms, the reference for feedback.

On eq. (12). It moves the torso by the displacement of the preview CoM, as
if the whole mass moved with the torso. On JVRC-1 two things break that:
with the feet on the floor the legs stay partly behind (the multibody CoM
moves only about 0.83 times as far as the pelvis), and a swinging leg
(10.5 kg of 62.4) moves the CoM by itself. Since every cycle starts from the
true CoM (eqs. 9-11), the literal (12) counts the leg's CoM motion twice
and the torso velocity jumps at every connection; measured on the forward
walk, ZMP errors of 6 cm and then divergence. The generator therefore moves
the torso so that the whole-body CoM follows the preview CoM (first guess,
warm-started from the previous cycle's torso after the first cycle):

    Xh(t) = Xh(t0) + (Qh(t) - Q0(t)) / ρ,

where ``Q0(t)`` is the CoM with the torso held at ``Xh(t0)`` and the feet
and upper body moving as designed, and ``ρ = ∂Q/∂X`` (x and y) is measured
every cycle by moving the pelvis 1 mm with the feet fixed; then one Newton
step on the whole trajectory (the CoM of this torso, corrected by ρ) removes
the error of the linearisation. With ``ρ = 1`` and still limbs this is
exactly (12); step (h) adds ``ΔQh / ρ`` likewise. At the next connection the
torso velocity and acceleration are set (one Newton step through the same
central differences as (c)(d)) so that the next cycle starts with the CoM
velocity and acceleration this one planned; without that, the plans of
consecutive cycles disagreed and the ZMP showed a 20 ms ripple of 3 mm RMS.

On eqs. (10), (11). The CoM velocity by the forward difference (10) is off
by Q̈ Δt / 2, and (11) assumes the CoM velocity proportional to the torso's,
which a swinging leg breaks: on the forward walk (11) gave CoM accelerations
wrong by 0.4 m/s², a 35 mm ZMP error at every connection. By default the
start state therefore takes central differences of the whole-body CoM over
t0 - Δt, t0, t0 + Δt (Δt = 1 ms, the torso moved along its velocity and
acceleration, the limbs along their references), which needs no
proportionality. ``start_method="paper"`` uses (10) and (11) as written
(ratio bounded to [0.5, 1.5] ρ, ρ where the torso is nearly still).

Beyond the paper: the model error as feed-forward. Each cycle restarts the
correction (g) from zero, while the next main pass starts from the corrected
state and, not knowing why it is there, steers back to its cart-table
reference; on JVRC-1, whose 10.5 kg legs swing 0.4 m in 0.56 s, the two
passes then fight and a 9 mm RMS error remains. So the difference between
the multibody ZMP (f) and the cart-table ZMP of the main pass,
``d = P_mb - C q``, shifted by one cycle (held at its last value beyond the
0.72 s it is known), is subtracted from the next main pass's ZMP reference:
the main pass then plans the CoM that makes the *multibody* ZMP follow the
target, and (g) corrects what changed since. Measured (``shortcycle plan``),
RMS x error of the multibody ZMP: ``forward`` 23.6 mm uncorrected, 7.1 mm
with (g) alone, 2.4 mm with both; ``posture-walk`` 12.8, 4.0, 1.8 mm;
``turn`` 15.8, 4.5, 1.7 mm.

Beyond the paper: where the multibody ZMP is trusted. The configurations of (f) and (h)
lower the pelvis where a leg would stretch beyond the robot file's ``knee_margin``
(``WholeBody.configurations_at(..., lower=True)``); at a sample whose knees still come
within half of it (the pelvis at its largest drop) or whose floor would carry under 0.3
of the weight, the multibody ZMP is not the robot's (``WholeBody.trusted_zmp``: decimetres
to metres off, measured), and the cart-table ZMP stands for it: in (f) the model error
there is the last cycle's, held, and in (i) the cart-table ZMP plus that error plus the
correction's is what the feedback and the adjustment see.

The stage itself holds only what does not change (the robot, the correction
controller, the options); what one cycle hands to the next is a
:class:`StageState`, a value: every method returns a new one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import GenerationError, InputError
from shortcycle.generation.segment import CoMState
from shortcycle.generation.stage_state import (
    BodyReferences,
    StagePlan,
    StageState,
    StartState,
    TorsoState,
    WholeBodyResult,
    advanced,
)
from shortcycle.preview.controller import PreviewController, PreviewResult
from shortcycle.preview.table import GainTable
from shortcycle.robot.still_joints import LockedModel
from shortcycle.robot.whole_body import WholeBody

Array = NDArray[np.float64]

#: Samples after the segment whose multibody ZMP the foot placement adjustment also checks.
LOOK_AHEAD = 3
#: Δt of eq. (10) [s].
COM_DIFFERENCE_STEP = 0.001
#: Below this torso speed [m/s] eq. (11) uses the ratio ρ instead of Q̇ / Ẋ.
TORSO_SPEED_FLOOR = 1e-3
#: Bounds of Q̇ / Ẋ in eq. (11), relative to ρ; outside them the
#: proportionality assumption fails (e.g. arms moving while the torso is
#: nearly still) and the ratio is clipped.
RATIO_BOUNDS = (0.5, 1.5)
#: Pelvis displacement used to measure ρ = ∂Q/∂X [m].
RATIO_STEP = 0.001
#: Ways of taking the start state (c)(d), see the module doc.
START_METHODS = ("central", "paper")


class WholeBodyStage:
    """The whole body inside the generation cycle.

    Args:
        body: Kinematics and dynamics of the robot.
        table: Gain table (the correction pass uses its first ``n_correction`` gains).
        dt: Sampling period T [s].
        n_segment: Samples emitted per cycle (s / T).
        n_correction: Preview samples of the correction pass (tp2 / T).
        enabled: Apply the correction (g)-(h); when off, (f) and (i) still report the ZMP.
        start_method: "central" (default) or "paper" (eqs. 10, 11 as written); see the module doc.
        feedforward: Subtract the last cycle's model error from the main pass's
            reference (module doc); only with ``enabled``.
    """

    def __init__(
        self,
        body: WholeBody,
        table: GainTable,
        dt: float,
        n_segment: int,
        n_correction: int,
        enabled: bool = True,
        start_method: str = "central",
        feedforward: bool = True,
    ) -> None:
        if start_method not in START_METHODS:
            raise InputError("start_method", f"must be 'central' or 'paper', got {start_method!r}")
        self.feedforward = feedforward
        self.start_method = start_method
        self.body = body
        self.dt = dt
        self.n_segment = n_segment
        self.enabled = enabled
        self.correction = PreviewController(table, n_segment, n_correction)

    def initial_state(
        self, refs: BodyReferences, zmp_xy: Array, iterations: int = 8
    ) -> tuple[StageState, Array]:
        """The robot at rest with its CoM above ``zmp_xy`` [m]: its state and its CoM [m].

        The pelvis is moved horizontally until the multibody CoM is above the
        point (fixed-point iteration; the CoM moves almost rigidly with the pelvis).
        """
        position = zmp_xy.astype(float).copy()
        for _ in range(iterations):
            q, _ = self._configurations(position[None, :], refs, slice(0, 1))
            com = self.body.com(q[0])
            position -= com[:2] - zmp_xy
        q_rest = self._configurations(position[None, :], refs, slice(0, 1))[0][0].copy()
        zero = np.zeros(2)
        state = StageState(
            torso=TorsoState(position.copy(), zero.copy(), zero.copy()),
            q_previous=q_rest,
            last_sample=refs.sample(0, position),
        )
        return state, self.body.com(q_rest)

    def _configurations(
        self, torso_xy: Array, refs: BodyReferences, rows: slice | NDArray[np.int_]
    ) -> tuple[Array, bool]:
        """Whole-body configurations with the torso at ``torso_xy`` and the references of
        ``rows``, and whether a leg had to be clamped."""
        if isinstance(rows, slice):
            rows = np.arange(rows.start or 0, rows.stop)
        heights = np.full(torso_xy.shape[0], refs.pelvis_height)
        result = self.body.configurations_at(torso_xy, heights, refs.rpy, refs.feet, refs.upper, rows, True)
        return result.q, bool(result.clamped.any())

    def _locked(self, state: StageState, refs: BodyReferences) -> LockedModel:
        """The model for every batch of this cycle: the upper-body joints locked that hold
        their angle over the references and the last configuration (robot/still_joints.py)."""
        upper = np.vstack([state.q_previous[self.body.robot.upper_q][None, :], refs.upper])
        return self.body.still_model(upper, state.q_previous)

    def start_state(self, state: StageState, refs: BodyReferences) -> StartState:
        """(c)(d): CoM position, velocity, acceleration at t0 from the whole body, eqs. (9)-(11)."""
        X, V, A = state.torso.position, state.torso.velocity, state.torso.acceleration
        h = COM_DIFFERENCE_STEP
        locked = self._locked(state, refs)
        Q0, Q_after, Q_before, ratio = self._com_around(refs, 0, refs.extra_rows(False), X, V, A, locked)
        if self.start_method == "paper":
            Qd = (Q_after - Q0[:2]) / h  # eq. (10)
            r = np.divide(Qd, V, out=ratio.copy(), where=np.abs(V) > TORSO_SPEED_FLOOR)
            r = np.clip(r, RATIO_BOUNDS[0] * ratio, RATIO_BOUNDS[1] * ratio)
            Qdd = r * A  # eq. (11)
        else:
            Qd = (Q_after - Q_before) / (2.0 * h)
            Qdd = (Q_after - 2.0 * Q0[:2] + Q_before) / (h * h)
        com = CoMState(q=np.stack([Q0[:2], Qd, Qdd]), u_prev=np.zeros(2))
        return StartState(com, float(Q0[2]), ratio, locked)

    def shifted(self, state: StageState, delta: Array, velocity: Array | None = None) -> StageState:
        """``state`` with the torso (and what follows from it) moved horizontally by ``delta`` [m]
        and ``velocity`` [m/s] added to its velocity."""
        torso = state.torso
        added = np.zeros(2) if velocity is None else velocity
        # the last emitted sample, with the torso moved and the feet where they were (leg IK again)
        last = state.last_sample
        moved = last.torso + delta
        height = np.array([self.body.robot.description.pelvis_height])  # lowered again if need be
        q = self.body.configurations_at(
            moved[None, :],
            height,
            last.rpy[None, :],
            last.feet[None, :],
            last.upper[None, :],
            np.zeros(1, np.int64),
            True,
        ).q[0]
        plan = None if state.plan is None else state.plan.moved(delta)
        return replace(
            state,
            torso=TorsoState(torso.position + delta, torso.velocity + added, torso.acceleration.copy()),
            q_previous=q,
            last_sample=replace(last, torso=moved),
            plan=plan,
        )

    def _first_guess(self, state: StageState, refs: BodyReferences, Qh: Array, rho: Array) -> Array:
        """Torso trajectory to start the Newton step from [m], shape (K + 1, 2).

        The previous cycle's torso shifted by one cycle and moved by the change of
        the preview CoM; on the first cycle, from the CoM Q0 with the torso held still.
        """
        K, n = Qh.shape[0] - 1, self.n_segment
        X0 = state.torso.position
        if state.plan is None:
            q_held, _ = self._configurations(np.tile(X0, (K + 1, 1)), refs, slice(0, K + 1))
            com_held = self.body.coms(q_held)[:, :2]
            return np.asarray((Qh - com_held) / rho + X0)
        torso_old, Qh_old = _shift(state.plan.torso, n), _shift(state.plan.com, n)
        guess = torso_old + (Qh - Qh_old) / rho
        return np.asarray(guess - (guess[0] - X0))

    def _com_around(
        self,
        refs: BodyReferences,
        row: int,
        extra: tuple[int, int],
        X: Array,
        V: Array,
        A: Array,
        locked: LockedModel,
    ) -> tuple[Array, Array, Array, Array]:
        """Whole-body CoM at a sample with the torso at X, and at +- Δt with the torso moved
        along V, A and the limbs along their references; and ρ = ∂Q/∂X there.

        Returns:
            CoM (3,) at the sample, CoM (x, y) at + Δt and at - Δt, and ρ (2,).
        """
        torso, rows = _around(row, extra, X, V, A)
        return _com_figures(self.body.coms(self._configurations(torso, refs, rows)[0], locked))

    def run(
        self,
        state: StageState,
        start: StartState,
        refs: BodyReferences,
        zmp_ref: Array,
        main: PreviewResult,
        timer: Callable[[str], None],
    ) -> WholeBodyResult:
        """(e') torso from the CoM, (f) multibody ZMP, (g) correction, (h) corrected torso, (i) final ZMP.

        Args:
            state: The stage's state from the last cycle.
            start: This cycle's start state (c)(d).
            refs: Whole-body references at samples 0..K (and t0 + Δt).
            zmp_ref: ZMP reference over s + tp1 + tp2 [m], shape (K + N, 2).
            main: Main preview pass over K samples.
            timer: Called with the name of each section as it ends.
        """
        n, T = self.n_segment, self.dt
        K = main.u.shape[0]
        rho, zh = start.ratio, start.zh
        # eq. (12), generalised (module doc): first guess of the torso, then a Newton step
        Qh = main.q[:, 0, :]
        torso = self._first_guess(state, refs, Qh, rho)
        rows = slice(0, K + 1)
        q_guess, _ = self._configurations(torso, refs, rows)  # a guess: its clamps are not the cycle's
        locked = start.locked
        torso = torso + (Qh - self.body.coms(q_guess, locked)[:, :2]) / rho
        torso -= torso[0] - state.torso.position  # the connection stays where it is
        q_main, c2 = self._configurations(torso, refs, rows)
        zmp_main, trusted = self.body.trusted_zmp(np.vstack([state.q_previous[None, :], q_main]), T, locked)
        # elsewhere the cart-table's plus the last model error (the error held there)
        held = np.zeros((K, 2)) if state.model_error is None else state.model_error[:K]  # a view
        if not trusted.all():
            zmp_main = np.where(trusted[:, None], zmp_main, main.p[:K] + held)
        timer("f")
        model_error_now, model_error = None, state.model_error
        if self.enabled and self.feedforward:
            # what the cart-table model misses, for the next cycle's main pass (module doc)
            model_error_now = zmp_main - main.p[:K]
            model_error = advanced(model_error_now, n)
        # (g) correction with zero initial state, previewing the error over s + tp2
        if self.enabled:
            error_ref = zmp_ref[:K] - zmp_main
            correction = self.correction.run(zh, np.zeros((3, 2)), np.zeros(2), error_ref)
            delta, delta_zmp = correction.q, correction.p[:n]  # (n + 1, 3, 2), (n, 2)
        else:
            delta, delta_zmp = np.zeros((n + 1, 3, 2)), np.zeros((n, 2))
        timer("g")
        # (h) corrected torso for the emitted samples and the next start; the torso state at
        # the next connection, first from the torso trajectory (its IK in the same batch)
        torso_corrected = torso[: n + 1] + delta[:, 0, :] / rho
        X = torso_corrected[n].copy()
        V = (torso[n + 1] - torso[n - 1]) / (2.0 * T) + delta[n, 1, :] / rho
        A = (torso[n + 1] - 2.0 * torso[n] + torso[n - 1]) / (T * T) + delta[n, 2, :] / rho
        around, around_rows = _around(n, refs.extra_rows(True), X, V, A)
        q_all, c3 = self._configurations(
            np.vstack([torso_corrected, around]), refs, np.concatenate([np.arange(n + 1), around_rows])
        )
        q_corr = q_all[: n + 1]
        timer("h")
        # (i) multibody ZMP of the corrected 20 ms
        zmp_gen, trusted = self.body.trusted_zmp(np.vstack([state.q_previous[None, :], q_corr]), T, locked)
        if not trusted.all():
            zmp_gen = np.where(trusted[:, None], zmp_gen, main.p[:n] + held[:n] + delta_zmp)
        coms = self.body.coms(np.concatenate([q_corr[:n], q_all[n + 1 :]]), locked)
        com = coms[:n]
        # one Newton step on the torso velocity and acceleration so that the next cycle's
        # start state (c)(d) finds the CoM velocity and acceleration this cycle planned
        h = COM_DIFFERENCE_STEP
        Q, after, before, rho_n = _com_figures(coms[n:])
        V = V + (main.q[n, 1, :] + delta[n, 1, :] - (after - before) / (2.0 * h)) / rho_n
        A = A + (main.q[n, 2, :] + delta[n, 2, :] - (after - 2.0 * Q[:2] + before) / (h * h)) / rho_n
        timer("i")
        new_state = StageState(
            torso=TorsoState(position=X, velocity=V, acceleration=A),
            q_previous=q_corr[n - 1].copy(),
            last_sample=refs.sample(n - 1, torso_corrected[n - 1]),
            model_error=model_error,
            plan=StagePlan(torso.copy(), Qh.copy(), main.u.copy()),
        )
        return WholeBodyResult(
            q=q_corr[:n].copy(),
            zmp_gen=zmp_gen,
            zmp_main=zmp_main[:n].copy(),
            zmp_ahead=zmp_main[n : n + LOOK_AHEAD].copy(),
            com=com,
            correction=delta[:n, 0, :].copy(),
            clamped=c2 or c3,
            model_error_now=model_error_now,
            state=new_state,
        )

    def continued(self, state: StageState, refs: BodyReferences) -> tuple[Array, StageState]:
        """The next cycle from the last plan's torso (for a failed or late generation): the
        configurations of samples 0..n, and the stage's state after it, whose plan, model
        error and torso are those of the plan one cycle on (so that the cycle after a
        continuation starts as it would after its own generation).

        Args:
            state: The stage's state (its plan starts one cycle before this one).
            refs: Whole-body references at the samples of this cycle.
        """
        if state.plan is None:
            raise GenerationError("no previous plan to continue")
        n = self.n_segment
        plan = state.plan.advanced(n)  # this cycle's samples first, held past the plan's end
        ahead = plan.torso[: n + 2]
        torso = ahead[: n + 1]
        q, _ = self._configurations(torso, refs, slice(0, n + 1))
        # the plan's torso velocity and acceleration at the next connection (central differences)
        velocity = (ahead[n + 1] - ahead[n - 1]) / (2.0 * self.dt)
        acceleration = (ahead[n + 1] - 2.0 * ahead[n] + ahead[n - 1]) / self.dt**2
        new_state = replace(
            state,
            torso=TorsoState(torso[n].copy(), velocity, acceleration),
            q_previous=q[n - 1].copy(),
            last_sample=refs.sample(n - 1, torso[n - 1]),
            model_error=None if state.model_error is None else advanced(state.model_error, n),
            plan=plan,
        )
        return q, new_state


def _around(row: int, extra: tuple[int, int], X: Array, V: Array, A: Array) -> tuple[Array, NDArray[np.int_]]:
    """Torso positions and reference rows for the CoM at a sample, at +- Δt along (V, A),
    and with the pelvis moved by the ratio step in x and in y."""
    h = COM_DIFFERENCE_STEP
    along, curve = V * h, 0.5 * A * (h * h)
    torso = np.empty((5, 2))
    torso[:] = X
    torso[1] += along + curve
    torso[2] += curve - along
    torso[3, 0] += RATIO_STEP
    torso[4, 1] += RATIO_STEP
    return torso, np.array([row, extra[0], extra[1], row, row])


def _com_figures(com: Array) -> tuple[Array, Array, Array, Array]:
    """The figures of :meth:`WholeBodyStage._com_around` from the CoM [m] (5, 3) of the five
    configurations of :func:`_around`."""
    ratio = np.array([com[3, 0] - com[0, 0], com[4, 1] - com[0, 1]]) / RATIO_STEP
    return com[0], com[1, :2], com[2, :2], ratio


def _shift(x: Array, n: int) -> Array:
    """``x`` advanced by ``n`` samples, the last ones extrapolated linearly."""
    shifted = np.empty(x.shape)
    shifted[: x.shape[0] - n] = x[n:]
    last, step = x[-1], x[-1] - x[-2]
    for j in range(1, n + 1):
        shifted[x.shape[0] - n - 1 + j] = last + j * step
    return shifted
