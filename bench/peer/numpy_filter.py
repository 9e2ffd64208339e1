"""The subgoal particle filter of T²-VLM (paper Section 3.2, Algorithm 1) in numpy,
vectorised over particles: the same algorithm, settings and inputs as the Rust crate
``t2reward-filter``, written the way a numpy user would write it.

Per frame (``SubgoalFilter.update``), in the paper's order:

1. motion of every observed subgoal's particles: constant velocity,
   ``h_t = clip(h_{t-1} + alpha (h_{t-1} - h_{t-2}) + N(0, beta^2), 0, 1)``; the
   particles of a subgoal whose target was not detected hold still (``hold``, the
   default) or move anyway (``propagate``, Algorithm 1 read literally);
2. the product likelihood over the observed subgoals,
   ``w_k = prod_i (h_i d0_i + (1 - h_i) d1_i + epsilon)``; an unobserved subgoal
   contributes no factor;
3. normalisation; weights that are all zero, negative or not finite become uniform
   (counted as degenerate);
4. ``h_hat = sum_k w_k h_k``, before resampling;
5. systematic resampling with one ``u ~ U[0, 1)``, half-open intervals
   ``[c_{i-1}, c_i)`` and the last cumulative weight clamped to 1; equal weights keep
   every particle once. Current and previous state move together.

``EpisodeTracker`` adds the decision clock and the reward
``sigma(h_hat_t - h_hat at the previous decision)`` (``signed`` or the paper's
``abs``). Randomness comes from numpy's PCG64 seeded per filter, so a run is
reproducible, though not bit-identical to the Rust filter (another generator and
``float64`` particle states where the crate stores ``float32``).

``step_many`` steps many trackers one frame each in one pass, as a server of vectorised
actors would: the particles of every tracker with the same K and N stacked into one
G x K x N array, each step above one numpy call over the stack. Each tracker keeps its
own generator and draws from it what ``SubgoalFilter.update`` draws, in the same
order, so a tracker stepped in a batch follows the same trajectory as one stepped
alone (to the last bits of a matrix product).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

RewardMode = Literal["signed", "abs"]
UnobservedMotion = Literal["hold", "propagate"]

MAX_PARTICLES = 10_000


@dataclass(frozen=True)
class FilterConfig:
    """The crate's ``FilterConfig``, with the paper's values as defaults."""

    particles: int = 100
    alpha: float = 0.7
    beta: float = 0.04
    epsilon: float = 1e-3
    completion_threshold: float = 0.5
    decision_interval: int = 0
    reward_mode: RewardMode = "signed"
    subgoal_weights: tuple[float, ...] | None = None
    unobserved_motion: UnobservedMotion = "hold"
    seed: int = 0

    def validate(self, n_subgoals: int) -> None:
        """Raises ``ValueError`` naming the first setting out of range."""
        checks = [
            ("subgoals", n_subgoals >= 1, "at least one subgoal"),
            ("particles", 1 <= self.particles <= MAX_PARTICLES, "an integer in 1..=10000"),
            ("alpha", 0.0 <= self.alpha <= 1.0, "a number in [0, 1]"),
            ("beta", np.isfinite(self.beta) and self.beta > 0.0, "a finite number > 0"),
            ("epsilon", np.isfinite(self.epsilon) and self.epsilon > 0.0, "a finite number > 0"),
            ("completion_threshold", 0.0 < self.completion_threshold < 1.0, "a number in (0, 1)"),
            ("reward_mode", self.reward_mode in ("signed", "abs"), "signed or abs"),
            ("unobserved_motion", self.unobserved_motion in ("hold", "propagate"), "hold or propagate"),
        ]
        if self.subgoal_weights is not None:
            weights = np.asarray(self.subgoal_weights, dtype=np.float64)
            checks.append(("subgoal_weights", weights.shape == (n_subgoals,), "one weight per subgoal"))
            checks.append(
                ("subgoal_weights", bool(np.all(np.isfinite(weights) & (weights >= 0))), "finite, non-negative")
            )
        for field, ok, expected in checks:
            if not ok:
                raise ValueError(f"invalid {field}: expected {expected}")

    def resolved_subgoal_weights(self, n_subgoals: int) -> np.ndarray:
        if self.subgoal_weights is None:
            return np.full(n_subgoals, 1.0 / n_subgoals)
        return np.asarray(self.subgoal_weights, dtype=np.float64)


class Observation:
    """One frame's evidence for N subgoals: ``d0``/``d1`` (distances of the target from
    the unsatisfied and satisfied regions over the image diagonal) where observed.
    Allocated once and refilled every frame, as the crate's ``Observation``."""

    def __init__(self, n_subgoals: int):
        self.d0 = np.zeros(n_subgoals)
        self.d1 = np.zeros(n_subgoals)
        self.observed = np.zeros(n_subgoals, dtype=bool)

    def __len__(self) -> int:
        return len(self.observed)

    def set(self, index: int, d0: float, d1: float) -> None:
        if not (np.isfinite(d0) and np.isfinite(d1) and d0 >= 0.0 and d1 >= 0.0):
            raise ValueError(f"distances of subgoal {index} must be finite and >= 0, got {d0}, {d1}")
        self.d0[index] = d0
        self.d1[index] = d1
        self.observed[index] = True

    def set_unobserved(self, index: int) -> None:
        self.observed[index] = False

    def clear(self) -> None:
        self.observed[:] = False

    def unobserved_count(self) -> int:
        return int(len(self.observed) - np.count_nonzero(self.observed))


def propagate(current: np.ndarray, previous: np.ndarray, noise: np.ndarray, alpha: float) -> np.ndarray:
    """Constant-velocity motion of particle states (any shape): ``clip(h_{t-1} +
    alpha (h_{t-1} - h_{t-2}) + noise, 0, 1)``, a new array."""
    moved = current + alpha * (current - previous)
    moved += noise
    np.clip(moved, 0.0, 1.0, out=moved)
    return moved


def product_likelihood(h: np.ndarray, d0: np.ndarray, d1: np.ndarray, epsilon: float) -> np.ndarray:
    """Unnormalised weight per particle: the product over the columns of ``h`` (the
    observed subgoals, K x M) of ``h d0 + (1 - h) d1 + epsilon``, written as
    ``(d1 + epsilon) + (d0 - d1) h``."""
    factors = h * (d0 - d1)
    factors += d1 + epsilon
    return np.prod(factors, axis=1)


def normalize_weights(weights: np.ndarray) -> bool:
    """Normalises ``weights`` in place; returns False (and makes them uniform) when they
    are all zero, one is negative or NaN, or the sum is not finite."""
    total = weights.sum()
    if np.isfinite(total) and total > 0.0 and bool(np.all(weights >= 0.0)):
        weights *= 1.0 / total
        return True
    weights.fill(1.0 / len(weights))
    return False


def systematic_indices(weights: np.ndarray, u: float) -> np.ndarray | None:
    """Particle k takes the state of particle ``i`` with ``u^k = (k + u) / K`` in
    ``[c_{i-1}, c_i)``, the last cumulative weight ``c_K`` counting as exactly 1.
    ``None`` means "keep every particle once": equal weights, or weights that cannot be
    normalised.

    As in the crate, the points are not computed (``(K - 1 + u) / K`` can round to 1
    and fall past the last interval): particle ``i`` counts the points below its
    cumulative weight, ``n_i = ceil(K c_i - u)``, and ``index(k) = #{i : n_i <= k}``."""
    k = len(weights)
    total = weights.sum()
    proper = np.isfinite(total) and total > 0.0 and bool(np.all(weights >= 0.0))
    if not proper or bool(np.all(weights == weights[0])):
        return None
    cumulative = np.cumsum(weights[:-1]) * (1.0 / total)
    below = np.clip(np.ceil(k * cumulative - u), 0, k).astype(np.intp)
    below[cumulative >= 1.0] = k
    counts = np.bincount(below, minlength=k + 1)
    # The last cumulative weight is 1: its particle has every point below it.
    counts[k] += 1
    return np.cumsum(counts[:k])


class SubgoalFilter:
    """K particles of the N-subgoal state, current and previous, as K x N arrays."""

    def __init__(self, config: FilterConfig, h0):
        h0 = [bool(s) for s in h0]
        config.validate(len(h0))
        k, n = config.particles, len(h0)
        start = np.array([1.0 if s else 0.0 for s in h0])
        self.config = config
        self.current = np.tile(start, (k, 1))
        self.previous = self.current.copy()
        self.weights = np.full(k, 1.0 / k)
        self.h_hat = start.copy()
        self.rng = np.random.Generator(np.random.PCG64(config.seed))
        self.degenerate_weights = 0
        self._all = np.arange(n)

    @property
    def subgoals(self) -> int:
        return self.current.shape[1]

    def update(self, observation: Observation) -> np.ndarray:
        """Advances one frame; returns ``h_hat`` (one value per subgoal)."""
        n = self.subgoals
        if len(observation) != n:
            raise ValueError(f"observation has {len(observation)} subgoals, the filter tracks {n}")
        cfg = self.config
        observed = observation.observed
        every = bool(observed.all())
        moving = self._all if every or cfg.unobserved_motion == "propagate" else np.flatnonzero(observed)
        weighed = self._all if every else np.flatnonzero(observed)

        # Motion: constant velocity plus N(0, beta^2) noise, clipped to [0, 1].
        if len(moving) == n:
            noise = self.rng.normal(0.0, cfg.beta, size=self.current.shape)
            moved = propagate(self.current, self.previous, noise, cfg.alpha)
            self.previous, self.current = self.current, moved
        elif len(moving):
            last = self.current[:, moving]
            noise = self.rng.normal(0.0, cfg.beta, size=last.shape)
            self.current[:, moving] = propagate(last, self.previous[:, moving], noise, cfg.alpha)
            self.previous[:, moving] = last

        # Likelihood: one factor per observed subgoal, none for the others.
        if len(weighed) == n:
            weights = product_likelihood(self.current, observation.d0, observation.d1, cfg.epsilon)
        elif len(weighed):
            h = self.current[:, weighed]
            weights = product_likelihood(h, observation.d0[weighed], observation.d1[weighed], cfg.epsilon)
        else:
            weights = np.ones(len(self.weights))
        if not normalize_weights(weights):
            self.degenerate_weights += 1
        self.weights = weights

        # The estimate, before resampling.
        self.h_hat = np.clip(weights @ self.current, 0.0, 1.0)

        indices = systematic_indices(weights, float(self.rng.random()))
        if indices is not None:
            self.current = self.current[indices]
            self.previous = self.previous[indices]
        return self.h_hat


@dataclass(frozen=True)
class Decision:
    frame: int
    number: int
    reward: float
    h_hat: np.ndarray
    delta: np.ndarray
    done: bool


class EpisodeTracker:
    """The filter, the decision clock (flagged frames, plus every ``decision_interval``
    frames when it is > 0) and the reward at decisions."""

    def __init__(self, config: FilterConfig, h0):
        self.filter = SubgoalFilter(config, h0)
        self.config = config
        n = self.filter.subgoals
        self.reward_weights = config.resolved_subgoal_weights(n)
        self.baseline = self.filter.h_hat.copy()
        self.frames = 0
        self.decisions = 0
        self.unobserved = 0
        self.total_reward = 0.0
        self._since_decision = 0

    @property
    def h_hat(self) -> np.ndarray:
        return self.filter.h_hat

    def done(self) -> bool:
        return bool(np.all(self.filter.h_hat > self.config.completion_threshold))

    def step(self, observation: Observation, decision_flag: bool) -> Decision | None:
        h_hat = self.filter.update(observation)
        self.frames += 1
        self.unobserved += observation.unobserved_count()
        self._since_decision += 1
        interval = self.config.decision_interval
        if not (decision_flag or (interval > 0 and self._since_decision >= interval)):
            return None
        self._since_decision = 0
        delta = h_hat - self.baseline
        self.baseline = h_hat.copy()
        terms = np.abs(delta) if self.config.reward_mode == "abs" else delta
        reward = float(self.reward_weights @ terms)
        self.decisions += 1
        self.total_reward += reward
        return Decision(
            frame=self.frames,
            number=self.decisions,
            reward=reward,
            h_hat=h_hat,
            delta=delta,
            done=self.done(),
        )


def step_many(
    trackers: list[EpisodeTracker],
    d0: np.ndarray,
    d1: np.ndarray,
    observed: np.ndarray,
    decision_flags: list[bool],
) -> list[Decision | None]:
    """One frame for each of ``trackers`` (distinct ones): ``EpisodeTracker.step`` for
    each, vectorised over the trackers. ``d0``, ``d1`` and ``observed`` hold every
    tracker's subgoals one after the other (tracker 0's N_0 values, then tracker 1's,
    ...); where ``observed`` is False the distances are ignored. Returns each tracker's
    decision or None, in order."""
    sizes = [t.filter.subgoals for t in trackers]
    groups: dict[tuple[int, int], list[int]] = {}
    for i, t in enumerate(trackers):
        groups.setdefault((t.config.particles, sizes[i]), []).append(i)
    if len(groups) == 1:
        ((_, n),) = groups
        shape = (len(trackers), n)
        return _step_group(trackers, d0.reshape(shape), d1.reshape(shape), observed.reshape(shape), decision_flags)
    out: list[Decision | None] = [None] * len(trackers)
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    for (_, n), members in groups.items():
        rows = (starts[members][:, None] + np.arange(n)).ravel()
        shape = (len(members), n)
        decisions = _step_group(
            [trackers[i] for i in members],
            d0[rows].reshape(shape),
            d1[rows].reshape(shape),
            observed[rows].reshape(shape),
            [decision_flags[i] for i in members],
        )
        for i, decision in zip(members, decisions):
            out[i] = decision
    return out


def _step_group(
    trackers: list[EpisodeTracker], d0: np.ndarray, d1: np.ndarray, observed: np.ndarray, flags: list[bool]
) -> list[Decision | None]:
    """``step_many`` for trackers of one K and N: d0, d1, observed are G x N."""
    filters = [t.filter for t in trackers]
    configs = [t.config for t in trackers]
    g, n = observed.shape
    h_hat = _update_group(filters, configs, d0, d1, observed)

    unobserved = (n - np.count_nonzero(observed, axis=1)).tolist()
    decide = []
    for i, t in enumerate(trackers):
        t.frames += 1
        t.unobserved += unobserved[i]
        t._since_decision += 1
        interval = configs[i].decision_interval
        if flags[i] or (interval > 0 and t._since_decision >= interval):
            decide.append(i)
    out: list[Decision | None] = [None] * g
    if not decide:
        return out
    rows = decide if len(decide) < g else slice(None)
    chosen = [trackers[i] for i in decide]
    now = h_hat[rows]
    delta = now - np.stack([t.baseline for t in chosen])
    abs_rows = [j for j, t in enumerate(chosen) if t.config.reward_mode == "abs"]
    terms = delta
    if abs_rows:
        terms = delta.copy()
        terms[abs_rows] = np.abs(delta[abs_rows])
    rewards = np.einsum("gn,gn->g", np.stack([t.reward_weights for t in chosen]), terms).tolist()
    thresholds = np.array([t.config.completion_threshold for t in chosen])
    done = np.all(now > thresholds[:, None], axis=1).tolist()
    baselines = now.copy()
    for j, (i, t) in enumerate(zip(decide, chosen)):
        t._since_decision = 0
        t.baseline = baselines[j]
        t.decisions += 1
        t.total_reward += rewards[j]
        out[i] = Decision(
            frame=t.frames, number=t.decisions, reward=rewards[j], h_hat=now[j], delta=delta[j], done=done[j]
        )
    return out


def _update_group(
    filters: list[SubgoalFilter], configs: list[FilterConfig], d0: np.ndarray, d1: np.ndarray, observed: np.ndarray
) -> np.ndarray:
    """``SubgoalFilter.update`` for G filters of one K and N at once; returns the G x N
    ``h_hat``. Each filter's generator gives what its own update would draw: the motion
    noise of its moving subgoals (K x moving, row-major), then the resampling point."""
    g, n = observed.shape
    k = configs[0].particles
    current = np.stack([f.current for f in filters])
    previous = np.stack([f.previous for f in filters])
    propagate_all = np.array([c.unobserved_motion == "propagate" for c in configs])
    moving = observed | propagate_all[:, None]
    every_moving = bool(moving.all())

    # Motion: N(0, beta^2) noise drawn per filter (normal(0, beta) is beta times a
    # standard normal), constant velocity, clipped to [0, 1].
    noise = np.zeros((g, k, n))
    moving_counts = np.count_nonzero(moving, axis=1).tolist()
    for i, f in enumerate(filters):
        m = moving_counts[i]
        if m == n:
            f.rng.standard_normal(out=noise[i])
        elif m:
            noise[i][:, moving[i]] = f.rng.standard_normal((k, m))
    noise *= np.array([c.beta for c in configs])[:, None, None]
    alpha = np.array([c.alpha for c in configs])[:, None, None]
    moved = current + alpha * (current - previous)
    moved += noise
    np.clip(moved, 0.0, 1.0, out=moved)
    if every_moving:
        previous, current = current, moved
    else:
        mask = moving[:, None, :]
        previous = np.where(mask, current, previous)
        current = np.where(mask, moved, current)

    # Likelihood: one factor per observed subgoal (a factor of 1 for the others).
    epsilon = np.array([c.epsilon for c in configs])[:, None]
    factors = current * (d0 - d1)[:, None, :]
    factors += (d1 + epsilon)[:, None, :]
    if not observed.all():
        factors = np.where(observed[:, None, :], factors, 1.0)
    # np.prod over the short last axis, column by column (the same products in the same
    # order, several times faster than a reduction over an axis of a few elements).
    weights = factors[:, :, 0].copy()
    for i in range(1, n):
        weights *= factors[:, :, i]

    # Normalisation; improper rows become uniform and count as degenerate.
    total = weights.sum(axis=1)
    proper = np.isfinite(total) & (total > 0.0) & np.all(weights >= 0.0, axis=1)
    if proper.all():
        weights *= (1.0 / total)[:, None]
    else:
        weights[proper] *= (1.0 / total[proper])[:, None]
        weights[~proper] = 1.0 / k
        for i in np.flatnonzero(~proper).tolist():
            filters[i].degenerate_weights += 1

    h_hat = np.clip(np.matmul(weights[:, None, :], current)[:, 0, :], 0.0, 1.0)

    # Systematic resampling (``systematic_indices`` row by row); equal weights keep
    # every particle once.
    u = np.array([f.rng.random() for f in filters])
    total = weights.sum(axis=1)
    cumulative = np.cumsum(weights[:, :-1], axis=1) * (1.0 / total)[:, None]
    below = np.clip(np.ceil(k * cumulative - u[:, None]), 0, k).astype(np.intp)
    below[cumulative >= 1.0] = k
    below += (k + 1) * np.arange(g)[:, None]
    counts = np.bincount(below.ravel(), minlength=g * (k + 1)).reshape(g, k + 1)
    counts[:, k] += 1
    indices = np.cumsum(counts[:, :k], axis=1)
    keep = ~(np.isfinite(total) & (total > 0.0)) | np.all(weights == weights[:, :1], axis=1)
    if keep.any():
        indices[keep] = np.arange(k)
    # Rows of the stack flattened to G K particles: particle k of filter i is row i K + k.
    indices += k * np.arange(g)[:, None]
    rows = indices.ravel()
    current = np.take(current.reshape(g * k, n), rows, axis=0).reshape(g, k, n)
    previous = np.take(previous.reshape(g * k, n), rows, axis=0).reshape(g, k, n)

    for i, f in enumerate(filters):
        f.current = current[i]
        f.previous = previous[i]
        f.weights = weights[i]
        f.h_hat = h_hat[i]
    return h_hat
