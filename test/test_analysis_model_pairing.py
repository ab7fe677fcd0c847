"""Measured blocks paired with a late model stream (analysis/model_pairing.py), fed to the
ConditionStream as the condition_monitor node feeds it: a model whose blocks arrive seconds after
the measured ones still gives the model-based residual in every window; a model that never arrives
is reported as such and costs the alarms one wait, not one per window; nothing is dropped and the
buffer stays bounded."""
from __future__ import annotations

import math

import numpy as np
import pytest
from test_cli_condition import DT, SPEED, Z, synthetic_stream

from gear_dynamics.analysis.condition_monitor import Level, MonitorConfig
from gear_dynamics.analysis.condition_stream import ConditionStream
from gear_dynamics.analysis.model_pairing import LATE, LIVE, NONE, SILENT, ModelPairing

N = 200                          # samples per block: 0.02 s


def blocks(revs=40, bump_from_rev=None):
    t, measured, clean, phi = synthetic_stream(revs, bump_from_rev=bump_from_rev, seed=3)
    k = len(t) // N
    meas = [(t[i * N:(i + 1) * N], measured[i * N:(i + 1) * N], phi[i * N:(i + 1) * N],
             np.full(N, SPEED)) for i in range(k)]
    model = [(t[i * N:(i + 1) * N], clean[i * N:(i + 1) * N]) for i in range(k)]
    return meas, model


def run(pairing, meas, model, model_lag_blocks=None, model_stops_at=None):
    """Feed the measured blocks in order and model block i after measured block i + lag (None: no
    model); returns (windows, most blocks held, released blocks, statuses seen)."""
    stream = ConditionStream(MonitorConfig(teeth=Z, revolutions_per_window=4, baseline_windows=5))
    windows, held, released, statuses = [], 0, [], set()
    for i, block in enumerate(meas):
        pairing.add_measured(block)
        j = i - model_lag_blocks if model_lag_blocks is not None else -1
        if 0 <= j < len(model) and (model_stops_at is None or j < model_stops_at):
            pairing.add_model(*model[j])
        held = max(held, len(pairing.pending))
        statuses.add(pairing.status)
        for b, m in pairing.release():
            released.append(b[0][0])
            windows += stream.push(b[0], b[1], b[2], b[3], m)
    return windows, held, released, statuses


def test_a_model_two_seconds_late_still_gives_the_model_residual_in_every_window():
    meas, model = blocks(120, bump_from_rev=60)
    lag = 100                                   # model blocks arrive 100 blocks (2.0 s of stream) late
    pairing = ModelPairing(max_wait_s=10.0)
    windows, held, released, statuses = run(pairing, meas, model, model_lag_blocks=lag)
    assert [w.first_revolution for w in windows] == list(range(0, 4 * len(windows), 4)) and len(windows) >= 20
    assert all(math.isfinite(w.metrics["model_residual_rms"]) for w in windows)
    assert pairing.without_model == 0 and pairing.partial == 0
    assert LATE in statuses and NONE not in statuses and SILENT not in statuses
    assert pairing.lag_max_s == pytest.approx((lag + 1) * N * DT)      # seen as a measured block arrives
    assert held <= lag + 2                      # what the lag needs, not more
    # the last `lag` blocks wait for model blocks that never come (the feed ends): still pending, in order
    assert len(released) + len(pairing.pending) == len(meas) and released == sorted(released)
    after = [w for w in windows if w.first_revolution >= 60]
    assert len(after) >= 5 and all(w.level == Level.ERROR and w.tooth == 9 and w.scores["model_residual_rms"] > 6
                                   for w in after)


def test_the_old_half_second_wait_drops_the_late_model():
    meas, model = blocks(20)
    pairing = ModelPairing(max_wait_s=0.5)
    windows, _, _, _ = run(pairing, meas, model, model_lag_blocks=100)
    assert windows and not any(math.isfinite(w.metrics.get("model_residual_rms", math.nan)) for w in windows)
    assert pairing.with_model == 0 and pairing.without_model > 0


def test_a_model_that_never_arrives_is_reported_and_costs_one_wait():
    meas, model = blocks(20)
    pairing = ModelPairing(max_wait_s=1.0)
    assert pairing.status == LIVE                       # nothing measured yet: nothing waits
    windows, held, released, statuses = run(pairing, meas, model)
    assert pairing.status == NONE and NONE in statuses
    assert len(released) == len(meas) and pairing.without_model == len(meas) and not pairing.pending
    assert held == int(1.0 / (N * DT)) + 1              # the first second waited, then nothing did
    assert windows and not any(math.isfinite(w.metrics.get("model_residual_rms", math.nan)) for w in windows)


def test_a_model_that_stops_is_silent_then_nothing_waits_and_it_resumes():
    meas, model = blocks(60)
    pairing = ModelPairing(max_wait_s=1.0)
    _, _, released, statuses = run(pairing, meas, model, model_lag_blocks=10, model_stops_at=40)
    assert SILENT in statuses and pairing.status == SILENT
    assert len(released) == len(meas)                   # once silent, every block goes on
    assert pairing.with_model >= 40 and pairing.without_model > 0
    pairing.add_model(*model[-1])                       # it is heard again: waiting resumes
    assert pairing.status in (LIVE, LATE)


def test_model_samples_kept_are_bounded():
    meas, model = blocks(20)
    pairing = ModelPairing(max_wait_s=10.0, keep_s=0.5)
    run(pairing, meas, model, model_lag_blocks=0)
    assert len(pairing.model_t) <= (0.5 + 2 * N * DT) / DT and pairing.with_model == len(meas)


def test_a_model_not_under_the_same_drive_is_no_reference():
    """The fault demo's run 4: the live model, starved of CPU, found its drive input stale and ramped
    down while the rig ran on (here to 53 % of the speed from revolution 28): its DTE then looks like a fault."""
    meas, model = blocks(60)
    t_r = 28 * 2 * math.pi / SPEED

    def slowed(t, x):                       # from t_r on at 53 % of the speed: its mesh phase falls behind
        phi = Z * SPEED * np.where(t >= t_r, t_r + 0.53 * (t - t_r), t)
        y = 1e-6 * (1.0 + 0.2 * np.cos(phi) + 0.05 * np.cos(2 * phi + 0.3))
        return t, np.where(t >= t_r, y, x), np.where(t >= t_r, 0.53, 1.0) * SPEED
    ramp = [slowed(t, x) for t, x in model]

    def windows(with_speed):
        pairing = ModelPairing(max_wait_s=10.0)
        stream = ConditionStream(MonitorConfig(teeth=Z, revolutions_per_window=4, baseline_windows=5))
        out = []
        for (t, x, u, w), (tm, xm, wm) in zip(meas, ramp):
            pairing.add_measured((t, x, u, w), w if with_speed else None)
            pairing.add_model(tm, xm, wm if with_speed else None)
            for b, m in pairing.release():
                out += stream.push(b[0], b[1], b[2], b[3], m)
        return out
    unchecked = [w for w in windows(False) if w.first_revolution >= 28]
    assert any(w.level == Level.ERROR and w.worst_indicator == "model_residual_rms" for w in unchecked)  # false alarm
    checked = windows(True)
    assert all(math.isfinite(w.metrics["model_residual_rms"]) for w in checked if w.first_revolution + 4 <= 28)
    after = [w for w in checked if w.first_revolution >= 28]
    assert after and not any(math.isfinite(w.metrics.get("model_residual_rms", math.nan)) for w in after)
    assert all(w.level == Level.OK for w in after)
