"""The numpy filter of bench/peer behaves as the crate's filter is specified to: the
same resampling edge cases as the crate's unit tests, the paper's motion and
likelihood, hold for unobserved subgoals, and the crate's whole-episode behaviour
tests (crates/filter/tests/it/behaviour.rs) with their thresholds; and trackers stepped
together (``step_many``, the batch path) follow the trajectories they follow alone."""

from __future__ import annotations

import bench_repo  # noqa: F401  (puts the repository root on sys.path)
import numpy as np
import pytest

from bench.peer.numpy_filter import (
    EpisodeTracker,
    FilterConfig,
    Observation,
    SubgoalFilter,
    normalize_weights,
    product_likelihood,
    propagate,
    step_many,
    systematic_indices,
)

BELOW_ONE = np.nextafter(1.0, 0.0)
SATISFIED = (0.8, 0.0)
UNSATISFIED = (0.0, 0.8)
SEEDS = range(20)


def indices(weights, u):
    out = systematic_indices(np.asarray(weights, dtype=float), u)
    return list(range(len(weights))) if out is None else out.tolist()


def observation(entries):
    obs = Observation(len(entries))
    for i, entry in enumerate(entries):
        if entry is not None:
            obs.set(i, *entry)
    return obs


class TestSystematicResampling:
    def test_picks_the_interval_holding_each_point(self):
        w = [0.1, 0.2, 0.3, 0.4]
        assert indices(w, 0.5) == [1, 2, 3, 3]
        assert indices(w, 0.0) == [0, 1, 2, 3]
        assert indices(w, 0.9) == [1, 2, 3, 3]
        assert indices([1.0, 2.0, 3.0, 4.0], 0.5) == [1, 2, 3, 3]

    def test_zero_weight_particles_are_never_picked(self):
        assert indices([0.0, 1.0], 0.0) == [1, 1]
        assert indices([0.5, 0.0, 0.5], 0.0) == [0, 0, 2]
        assert indices([1.0, 1.0, 0.0], BELOW_ONE) == [0, 1, 1]

    def test_last_cumulative_weight_is_clamped(self):
        w = [0.3, 0.3, 0.3, 0.1]
        assert sum(w) < 1.0
        assert indices(w, BELOW_ONE) == [0, 1, 2, 3]

    def test_equal_and_degenerate_weights_keep_every_particle_once(self):
        assert systematic_indices(np.full(10, 0.1), BELOW_ONE) is None
        for w in ([0.0] * 4, [1.0, np.nan, 1.0, 1.0], [1.0, -1.0, 1.0, 1.0]):
            assert systematic_indices(np.asarray(w), 0.3) is None, w

    def test_one_hot_weight_takes_every_particle(self):
        assert indices([0.0, 0.0, 5.0, 0.0], 0.7) == [2, 2, 2, 2]

    def test_normalisation_sums_to_one_or_falls_back_to_uniform(self):
        w = np.array([1.0, 3.0])
        assert normalize_weights(w)
        assert w.tolist() == [0.25, 0.75]
        w = np.zeros(4)
        assert not normalize_weights(w)
        assert w.tolist() == [0.25] * 4
        w = np.array([1.0, np.inf])
        assert not normalize_weights(w)
        assert w.tolist() == [0.5, 0.5]


def test_motion_is_constant_velocity_clipped_to_the_unit_interval():
    current = np.array([0.5, 0.9, 0.1, 0.3])
    previous = np.array([0.4, 0.5, 0.3, 0.3])
    moved = propagate(current, previous, np.zeros(4), 0.7)
    np.testing.assert_allclose(moved, [0.57, 1.0, 0.0, 0.3])
    np.testing.assert_allclose(propagate(np.full(3, 0.5), np.full(3, 0.5), np.array([0.01, -0.02, 0.03]), 0.0),
                               [0.51, 0.48, 0.53])  # fmt: skip


def test_likelihood_is_the_papers_product_plus_epsilon():
    # Particle 0: h = (0.25, 1.0); particle 1: h = (0, 0).
    h = np.array([[0.25, 1.0], [0.0, 0.0]])
    w = product_likelihood(h, np.array([0.8, 0.5]), np.array([0.2, 0.1]), 1e-3)
    np.testing.assert_allclose(w, [0.351 * 0.501, 0.201 * 0.101])
    # A zero distance does not erase a particle.
    assert product_likelihood(np.zeros((1, 1)), np.array([0.9]), np.array([0.0]), 1e-3)[0] == pytest.approx(1e-3)


def test_held_subgoals_do_not_move_while_unobserved_and_propagated_ones_do():
    f = SubgoalFilter(FilterConfig(particles=50, seed=3), [True, False])
    before = f.current.copy(), f.previous.copy()
    for _ in range(5):
        f.update(Observation(2))
    np.testing.assert_array_equal(f.current, before[0])
    np.testing.assert_array_equal(f.previous, before[1])
    assert f.h_hat.tolist() == pytest.approx([1.0, 0.0], abs=1e-12)

    moving = SubgoalFilter(FilterConfig(particles=50, seed=3, unobserved_motion="propagate"), [True])
    moving.update(Observation(1))
    assert moving.h_hat[0] < 1.0


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_degenerate_frames_are_counted_and_weigh_uniformly():
    f = SubgoalFilter(FilterConfig(particles=4, seed=9), [False, False])
    big = np.finfo(float).max
    f.update(observation([(big, big), (big, big)]))
    assert f.degenerate_weights == 1
    assert f.weights.tolist() == [0.25] * 4
    f.update(observation([(0.5, 0.1), (0.5, 0.1)]))
    assert f.degenerate_weights == 1


def test_settings_out_of_range_are_refused():
    for bad in (FilterConfig(particles=0), FilterConfig(alpha=1.5), FilterConfig(beta=0.0),
                FilterConfig(epsilon=0.0), FilterConfig(completion_threshold=1.0)):  # fmt: skip
        with pytest.raises(ValueError):
            SubgoalFilter(bad, [False])
    with pytest.raises(ValueError):
        SubgoalFilter(FilterConfig(), [])


def test_satisfied_evidence_raises_h_hat_from_zero_above_the_threshold_within_30_frames():
    obs = observation([SATISFIED])
    for seed in SEEDS:
        f = SubgoalFilter(FilterConfig(seed=seed), [False])
        h = [f.update(obs)[0] for _ in range(30)]
        assert h[0] < 0.1, (seed, h)
        crossing = next((i for i, v in enumerate(h) if v > 0.5), None)
        assert crossing is not None, (seed, h)
        assert all(v > 0.5 for v in h[crossing:]), (seed, h)


def test_evidence_moves_only_the_subgoal_it_is_about():
    obs = observation([UNSATISFIED, SATISFIED, UNSATISFIED, None])
    for seed in SEEDS:
        f = SubgoalFilter(FilterConfig(seed=seed), [False, False, True, False])
        for _ in range(30):
            f.update(obs)
        h = f.h_hat
        assert h[0] < 0.2 and h[1] > 0.8 and h[2] < 0.2 and h[3] < 0.05, (seed, h)


def test_hidden_target_holds_h_hat_steady():
    seen = observation([SATISFIED, UNSATISFIED])
    hidden = observation([None, UNSATISFIED])
    net = []
    for seed in SEEDS:
        f = SubgoalFilter(FilterConfig(seed=seed), [False, False])
        for _ in range(30):
            before = f.update(seen)[0]
        trace = [f.update(hidden)[0] for _ in range(20)]
        assert max(abs(h - before) for h in trace) < 0.08, (seed, before, trace)
        net.append(trace[-1] - before)
    assert abs(np.mean(net)) < 0.02, net


def test_decisions_at_flags_and_every_interval_with_signed_and_abs_rewards():
    obs = observation([(0.6, 0.0), (0.6, 0.0)])
    tracker = EpisodeTracker(FilterConfig(decision_interval=3, seed=11), [False, True])
    previous = np.array([0.0, 1.0])
    frames = []
    for frame in range(1, 10):
        d = tracker.step(obs, decision_flag=frame == 5)
        if d is None:
            continue
        frames.append(d.frame)
        np.testing.assert_array_equal(d.delta, d.h_hat - previous)
        assert d.reward == pytest.approx(0.5 * d.delta[0] + 0.5 * d.delta[1])
        previous = d.h_hat.copy()
    # Frame 3 from the interval, 5 flagged, then 8 counted from frame 5.
    assert frames == [3, 5, 8]
    assert (tracker.frames, tracker.decisions) == (9, 3)

    undo = observation([UNSATISFIED])
    signed = EpisodeTracker(FilterConfig(seed=1), [True])
    paper = EpisodeTracker(FilterConfig(seed=1, reward_mode="abs"), [True])
    for _ in range(20):
        signed.step(undo, False)
        paper.step(undo, False)
    assert signed.step(undo, True).reward < -0.5
    assert paper.step(undo, True).reward > 0.5


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_trackers_stepped_together_follow_their_trajectories_alone():
    def trackers():
        # Two particle counts, two subgoal counts, hold and propagate, both reward
        # modes and a decision interval: several groups in one call.
        return [
            EpisodeTracker(
                FilterConfig(
                    particles=(50, 100)[i % 2],
                    seed=i,
                    alpha=0.5 + 0.02 * i,
                    unobserved_motion="propagate" if i % 3 == 0 else "hold",
                    reward_mode="abs" if i % 4 == 1 else "signed",
                    decision_interval=3 if i % 5 == 0 else 0,
                ),
                [j % 2 == 1 for j in range((2, 4)[i % 3 == 1])],
            )
            for i in range(12)
        ]

    alone, together = trackers(), trackers()
    rng = np.random.default_rng(0)
    for frame in range(60):
        d0s, d1s, seen, flags = [], [], [], []
        for t in alone:
            n = t.filter.subgoals
            d0, d1 = rng.uniform(0.0, 0.5, n), rng.uniform(0.0, 0.5, n)
            if frame == 20:
                # Every weight overflows: degenerate, uniform.
                d0[:] = d1[:] = np.finfo(float).max
            d0s.append(d0)
            d1s.append(d1)
            seen.append(rng.random(n) < 0.8)
            flags.append(bool(rng.random() < 0.5))
        decisions = step_many(together, np.concatenate(d0s), np.concatenate(d1s), np.concatenate(seen), flags)
        for t, u, d0, d1, observed, flag, batched in zip(alone, together, d0s, d1s, seen, flags, decisions):
            obs = Observation(len(observed))
            obs.d0[:], obs.d1[:], obs.observed[:] = d0, d1, observed
            single = t.step(obs, flag)
            np.testing.assert_array_equal(u.filter.current, t.filter.current)
            np.testing.assert_array_equal(u.filter.previous, t.filter.previous)
            np.testing.assert_array_equal(u.filter.weights, t.filter.weights)
            np.testing.assert_allclose(u.h_hat, t.h_hat, rtol=0, atol=1e-12)
            counts = (u.frames, u.decisions, u.unobserved, u.filter.degenerate_weights)
            assert counts == (t.frames, t.decisions, t.unobserved, t.filter.degenerate_weights)
            assert (batched is None) == (single is None)
            if single is not None:
                assert (batched.frame, batched.number, batched.done) == (single.frame, single.number, single.done)
                assert batched.reward == pytest.approx(single.reward, abs=1e-12)
    assert all(t.filter.degenerate_weights == 1 for t in together)
