"""Trapezoid planner: analytic single moves, look-ahead over collinear chains, junction models."""
from __future__ import annotations

import math

import numpy as np
import pytest

from costmodel.gcode.planner import Blocks, Junction, Planner, plan_time, trapezoid_time

BIG = 1e9


def _blocks(delta, feed, accel, *, jerk=(10.0, 10.0, 0.4, 5.0), corner=0.0, max_feed=BIG, max_acc=BIG):
    delta = np.asarray(delta, float).reshape(-1, 4)
    n = delta.shape[0]
    return Blocks(delta_mm=delta, feed_mm_s=np.full(n, float(feed)), accel_mm_s2=np.full(n, float(accel)),
                  max_feed_mm_s=np.full((n, 4), float(max_feed)), max_accel_mm_s2=np.full((n, 4), float(max_acc)),
                  jerk_mm_s=np.tile(np.asarray(jerk, float), (n, 1)), corner=np.full(n, float(corner)),
                  labels=np.zeros((n, 2), np.int64))


def test_trapezoid_from_rest_to_rest():
    # long move: accelerate to v, cruise, decelerate: t = L/v + v/a
    t = trapezoid_time(np.array([100.0]), np.array([50.0]), np.array([1000.0]), np.array([0.0]), np.array([0.0]))
    assert t[0] == pytest.approx(100 / 50 + 50 / 1000)
    # short move never reaches cruise: triangle, t = 2 sqrt(L/a)
    t = trapezoid_time(np.array([1.0]), np.array([50.0]), np.array([1000.0]), np.array([0.0]), np.array([0.0]))
    assert t[0] == pytest.approx(2 * math.sqrt(1.0 / 1000))


def test_trapezoid_with_entry_and_exit_speeds():
    L, v, a, v0, v1 = 20.0, 40.0, 500.0, 10.0, 5.0
    t = trapezoid_time(np.array([L]), np.array([v]), np.array([a]), np.array([v0]), np.array([v1]))[0]
    d_acc = (v * v - v0 * v0) / (2 * a)
    d_dec = (v * v - v1 * v1) / (2 * a)
    assert t == pytest.approx((v - v0) / a + (v - v1) / a + (L - d_acc - d_dec) / v)


@pytest.mark.parametrize("junction", ["junction_deviation", "klipper", "marlin_jerk", "prusa"])
def test_collinear_chain_equals_one_move(junction):
    # ten collinear 5 mm segments plan like one 50 mm move (look-ahead carries the speed through)
    n = 10
    chain = _blocks([[5.0, 0, 0, 0]] * n, 60.0, 800.0, corner=0.05 if junction == "junction_deviation" else 5.0)
    one = _blocks([[50.0, 0, 0, 0]], 60.0, 800.0, corner=0.05 if junction == "junction_deviation" else 5.0)
    t_chain = plan_time(chain, junction=junction).sum()
    t_one = plan_time(one, junction=junction).sum()
    assert t_chain == pytest.approx(t_one, rel=1e-9)
    if junction in ("junction_deviation", "klipper"):  # start and stop at rest
        assert t_one == pytest.approx(50 / 60 + 60 / 800)
    else:  # jerk models start and end at the safe (jerk) speed, 10 mm/s here
        assert t_one == pytest.approx(50 / 60 + 2 * (60 - 10) / 800 - 2 * (60 ** 2 - 10 ** 2) / 1600 / 60)


def test_sharp_corner_is_slower_than_straight():
    straight = _blocks([[10.0, 0, 0, 0], [10.0, 0, 0, 0]], 100.0, 2000.0, corner=5.0)
    corner = _blocks([[10.0, 0, 0, 0], [0, 10.0, 0, 0]], 100.0, 2000.0, corner=5.0)
    reverse = _blocks([[10.0, 0, 0, 0], [-10.0, 0, 0, 0]], 100.0, 2000.0, corner=5.0)
    for junction in ("klipper", "marlin_jerk", "prusa", "cura"):
        ts = plan_time(straight, junction=junction).sum()
        tc = plan_time(corner, junction=junction).sum()
        tr = plan_time(reverse, junction=junction).sum()
        assert ts < tc <= tr + 1e-12, junction


def test_marlin_jerk_corner_speed():
    # 90 degree corner at 100 mm/s with 10 mm/s jerk: the junction speed is limited so that the
    # per-axis speed change is 10 mm/s -> vmax_junction = 10 mm/s (classic jerk rule)
    b = _blocks([[100.0, 0, 0, 0], [0, 100.0, 0, 0]], 100.0, 1e6, jerk=(10.0, 10.0, 0.4, 5.0))
    t = plan_time(b, junction="marlin_jerk")
    # with huge acceleration the time is the distance over the speed
    assert t.sum() == pytest.approx(2.0, rel=1e-3)


def test_streaming_planner_matches_one_batch():
    rng = np.random.default_rng(3)
    d = np.zeros((3000, 4))
    d[:, :2] = rng.normal(size=(3000, 2)) * 3
    d[:, 3] = np.abs(rng.normal(size=3000)) * 0.1
    b = _blocks(d, 80.0, 1500.0)
    ref = plan_time(b, junction="prusa").sum()
    p = Planner(junction=Junction.PRUSA, keep_blocks=64, flush_blocks=500)
    total = 0.0
    for i in range(0, 3000, 250):
        sl = slice(i, i + 250)
        sub = Blocks(b.delta_mm[sl], b.feed_mm_s[sl], b.accel_mm_s2[sl], b.max_feed_mm_s[sl], b.max_accel_mm_s2[sl],
                     b.jerk_mm_s[sl], b.corner[sl], b.labels[sl])
        total += p.add(sub)[0].sum()
    total += p.finish()[0].sum()
    assert total == pytest.approx(ref, rel=1e-6)


def test_axis_feed_limit_caps_cruise():
    # Z move of 10 mm at a requested 50 mm/s with a 5 mm/s Z limit takes >= 2 s
    b = _blocks([[0, 0, 10.0, 0]], 50.0, 1e6, max_feed=BIG)
    b.max_feed_mm_s[:, 2] = 5.0
    assert plan_time(b, junction="marlin_jerk").sum() == pytest.approx(2.0, rel=1e-3)


def test_degenerate_inputs_are_finite():
    b = _blocks([[0, 0, 0, 0], [1e12, -1e12, 0, 0], [1e-12, 0, 0, 0]], 0.0, 0.0)
    for j in Junction:
        t = plan_time(b, junction=j)
        assert np.all(np.isfinite(t)) and np.all(t >= 0)
