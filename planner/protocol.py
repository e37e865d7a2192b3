"""The two-phase experiment protocol of Sec. 8: train with the reset rule, then evaluate frozen.

*Training phase*: ``n_train`` steps of the search with learning on, where a cell's
uncertainty is reset to 1 once it has been visited ``reset_after_visits`` times ("repeatedly
reset to 1 after they are visited a few times, thus creating greater opportunity for
learning"); the estimator learns from every observation. *Evaluation phase*: ``n_eval``
steps on a fresh map (the a priori map again) from the same start states, learning off; the
predictions the decisions used are compared with the true occupancies.

A strategy without a learned estimator (greedy, or cooperative with a fixed estimator) has
nothing to train, so its training phase is skipped. Its prediction error is that of the
estimator it would use; greedy is scored as assuming ``nu = 1`` (alone).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from planner.certainty import reaches
from planner.communication import CommStats, Communication
from planner.decision import DecisionContext
from planner.estimators import AloneEstimator, Observation, OccupancyEstimator
from planner.simulation import StepEvent, run_search
from planner.strategies import Strategy
from planner.team import TeamState
from planner.team_step import Loss, SearchParams


@dataclass(frozen=True)
class ProtocolSettings:
    """Lengths of the two phases and the training reset rule (Sec. 8)."""

    n_train: int = 100
    n_eval: int = 400
    reset_after_visits: int = 3

    def __post_init__(self) -> None:
        if self.n_train < 0:
            raise ValueError(f"n_train must be >= 0 steps, got {self.n_train}")
        if self.n_eval < 1:
            raise ValueError(f"n_eval must be >= 1 step, got {self.n_eval}")
        if self.reset_after_visits < 1:
            raise ValueError(f"reset_after_visits must be >= 1, got {self.reset_after_visits}")


def packed(ctx: DecisionContext) -> NDArray[np.bool_]:
    """Live vehicles ``(n,)`` that share their ``t + 1`` cell and heading with another live one.

    Such vehicles have identical states ``s_i(t)``; with one shared predictor (CL) they get
    identical rewards and move together (see ``planner.learning``). The forward candidate
    ``(cand_x, cand_y, cand_o)[:, 1]`` determines the ``t + 1`` cell and heading.
    """
    key = np.stack([ctx.cand_x[:, 1], ctx.cand_y[:, 1], ctx.cand_o[:, 1]], axis=1)
    alive = np.asarray(ctx.alive, dtype=bool)
    out = np.zeros(len(key), dtype=bool)
    if alive.any():
        _, inv, count = np.unique(key[alive], axis=0, return_inverse=True, return_counts=True)
        out[alive] = count[inv.reshape(-1)] > 1
    return out


class ErrorMeter:
    """Estimator wrapper that scores ``|nu_hat - nu_true|`` on every delivered observation.

    Counts live vehicles' allowed candidates only (the ones a decision can pick). Errors are
    kept per delivery, in total and for the vehicles in packs (:func:`packed`); ``learn`` is
    passed on to the wrapped estimator.
    """

    def __init__(self, inner: OccupancyEstimator) -> None:
        self.inner = inner
        self.abs_error_sum: list[float] = []
        self.n_predictions: list[int] = []
        self.packed_error_sum: list[float] = []
        self.n_packed: list[int] = []

    def predict(self, ctx: DecisionContext) -> NDArray[np.float64]:
        """Predictions of the wrapped estimator."""
        return self.inner.predict(ctx)

    def learn(self, obs: Observation, rng: np.random.Generator) -> None:
        """Score the predictions for ``obs.ctx`` (unchanged since, learning being off)."""
        mask = obs.ctx.allowed & (obs.alive & obs.ctx.alive)[:, None]
        err = np.abs(self.inner.predict(obs.ctx) - obs.nu2_true)
        self.abs_error_sum.append(float(err[mask].sum()))
        self.n_predictions.append(int(mask.sum()))
        in_pack = mask & packed(obs.ctx)[:, None]
        self.packed_error_sum.append(float(err[in_pack].sum()))
        self.n_packed.append(int(in_pack.sum()))
        self.inner.learn(obs, rng)


@dataclass(frozen=True)
class EvalStep:
    """One evaluation step: map figures, scans, and the team's cells (for path plots).

    ``scans`` = vehicle scans of searched cells at this step; ``repeat_scans`` = those on a
    cell scanned at an earlier step, plus all but one of several scans of one fresh cell.
    ``abs_error_sum`` / ``n_predictions``: prediction errors of the observations delivered
    at this step; ``packed_error_sum`` / ``n_packed`` the part of them made by vehicles in
    packs (:func:`packed`). ``x, y, o, alive`` (n,) the team at this step; ``comms`` its
    communication measures.
    """

    step: int
    certainty: float
    total_uncertainty: float
    scans: int
    repeat_scans: int
    abs_error_sum: float
    n_predictions: int
    packed_error_sum: float
    n_packed: int
    x: NDArray[np.int64]
    y: NDArray[np.int64]
    o: NDArray[np.int64]
    alive: NDArray[np.bool_]
    comms: CommStats | None = None


@dataclass(frozen=True)
class TrainStep:
    """One training step: certainty of the (reset) map and OCL copies made so far."""

    step: int
    certainty: float
    copies: int


@dataclass
class ProtocolResult:
    """Both phases' per-step records."""

    train: list[TrainStep] = field(default_factory=list)
    eval: list[EvalStep] = field(default_factory=list)

    @property
    def prediction_mae(self) -> float | None:
        """Mean ``|nu_hat - nu_true|`` over the evaluation phase (None without predictions)."""
        n = sum(r.n_predictions for r in self.eval)
        return sum(r.abs_error_sum for r in self.eval) / n if n else None

    @property
    def packed_share(self) -> float | None:
        """Share of the evaluation predictions made by vehicles in packs (None without any)."""
        n = sum(r.n_predictions for r in self.eval)
        return sum(r.n_packed for r in self.eval) / n if n else None

    def mae_split(self) -> tuple[float | None, float | None]:
        """Prediction MAE of vehicles in packs and of the others (None where there are none)."""
        n = sum(r.n_predictions for r in self.eval)
        n_in = sum(r.n_packed for r in self.eval)
        e = sum(r.abs_error_sum for r in self.eval)
        e_in = sum(r.packed_error_sum for r in self.eval)
        inside = e_in / n_in if n_in else None
        outside = (e - e_in) / (n - n_in) if n > n_in else None
        return inside, outside

    def overlap_until(self, level: float) -> float | None:
        """Share of repeat scans among all scans up to the first step at ``level`` certainty."""
        scans = repeats = 0
        for rec in self.eval:
            scans += rec.scans
            repeats += rec.repeat_scans
            if reaches(rec.certainty, 100.0 * level):
                return repeats / scans if scans else None
        return None


def _scans(record: StepEvent, seen: NDArray[np.bool_]) -> tuple[int, int]:
    """Count scans and repeat scans in the record's ``counts``; mark the cells in ``seen``."""
    hit = record.counts > 0
    total = int(record.counts.sum())
    fresh = int(np.count_nonzero(hit & ~seen))
    seen |= hit
    return total, total - fresh


def train(
    state: TeamState,
    z_prior: NDArray[np.float64],
    strategy: Strategy,
    params: SearchParams,
    rng: np.random.Generator,
    settings: ProtocolSettings,
    estimator: OccupancyEstimator | None,
    communication: Communication | None = None,
) -> list[TrainStep]:
    """Run the training phase (learning on, the reset rule), then freeze the estimator.

    Only an estimator with a ``learning`` switch (``planner.learning.LearnedEstimator``) is
    trained; for any other (or ``n_train = 0``) the phase is empty and draws nothing.
    """
    steps: list[TrainStep] = []
    learnable = estimator is not None and hasattr(estimator, "learning")
    if learnable and settings.n_train > 0:
        estimator.learning = True  # type: ignore[union-attr]
        train_params = replace(params, reset_after_visits=settings.reset_after_visits)
        for rec in run_search(
            state.copy(), z_prior, strategy, train_params, rng, settings.n_train,
            estimator=estimator, communication=communication,
        ):
            steps.append(TrainStep(rec.step, rec.certainty, int(getattr(estimator, "copies", 0))))
    if learnable:
        estimator.learning = False  # type: ignore[union-attr]
    return steps


def run_protocol(
    state: TeamState,
    z_prior: NDArray[np.float64],
    strategy: Strategy,
    params: SearchParams,
    rng: np.random.Generator,
    settings: ProtocolSettings,
    estimator: OccupancyEstimator | None = None,
    losses: tuple[Loss, ...] = (),
    observe: Callable[[StepEvent], None] | None = None,
    communication: Communication | None = None,
) -> ProtocolResult:
    """Run the training then the evaluation phase; ``estimator`` is the strategy's, if any.

    An estimator with a ``learning`` attribute (``planner.learning.LearnedEstimator``) is
    trained in the first phase and frozen for the second; scheduled ``losses`` apply to the
    evaluation phase, and ``observe`` (e.g. a targets' tracker) sees each evaluation record.
    ``communication`` applies to both phases (``planner.communication``).
    """
    result = ProtocolResult()
    result.train.extend(
        train(state, z_prior, strategy, params, rng, settings, estimator, communication))
    meter = ErrorMeter(estimator if estimator is not None else AloneEstimator())
    eval_params = replace(params, reset_after_visits=None)
    seen = np.zeros((params.area.lx, params.area.ly), dtype=bool)
    delivered = 0
    for rec in run_search(
        state.copy(),
        z_prior,
        strategy,
        eval_params,
        rng,
        settings.n_eval,
        estimator=meter,
        losses=losses,
        communication=communication,
    ):
        if observe is not None:
            observe(rec)
        scans, repeats = _scans(rec, seen)
        errs = meter.abs_error_sum[delivered:]
        preds = meter.n_predictions[delivered:]
        packed_errs = meter.packed_error_sum[delivered:]
        packed_preds = meter.n_packed[delivered:]
        delivered = len(meter.abs_error_sum)
        st = rec.state
        result.eval.append(
            EvalStep(
                step=rec.step,
                certainty=rec.certainty,
                total_uncertainty=rec.total_uncertainty,
                scans=scans,
                repeat_scans=repeats,
                abs_error_sum=float(sum(errs)),
                n_predictions=int(sum(preds)),
                packed_error_sum=float(sum(packed_errs)),
                n_packed=int(sum(packed_preds)),
                x=st.x.copy(),
                y=st.y.copy(),
                o=st.o.copy(),
                alive=st.alive.copy(),
                comms=rec.comms,
            )
        )
    return result
