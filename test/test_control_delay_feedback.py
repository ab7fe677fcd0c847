"""The sample-exact delay law (gear_dynamics/control/delay_feedback.py) against a direct
evaluation of u_k = g_d s(t_k - tau_d) + g_v s'(t_k - tau_v) on the same samples, the wash-out
against scipy.signal.lsim (the exact solution of the continuous filter for a piecewise-linear
input), and the limits against a hand-written saturation + slew loop."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from gear_dynamics.control.delay_feedback import DelayFeedback

H = 1e-4              # s, sample period of the stream


def stream(n=1000, seed=3):
    """A DTE-like signal (m) with a static part and several tones, and its exact rate (m/s)."""
    t = np.arange(n) * H
    rng = np.random.default_rng(seed)
    f = rng.uniform(50, 2000, 4)
    a = rng.uniform(0.2e-6, 1e-6, 4)
    ph = rng.uniform(0, 2 * np.pi, 4)
    x = 1.2e-5 + sum(ai * np.sin(2 * np.pi * fi * t + p) for ai, fi, p in zip(a, f, ph))
    r = sum(ai * 2 * np.pi * fi * np.cos(2 * np.pi * fi * t + p) for ai, fi, p in zip(a, f, ph))
    return x, r


def split(n, sizes=(37, 50, 13, 200, 1, 99)):
    """Block boundaries of uneven sizes covering 0..n."""
    out, k, i = [], 0, 0
    while k < n:
        m = min(sizes[i % len(sizes)], n - k)
        out.append((k, m))
        k += m
        i += 1
    return out


def run(fb, x, r, start=0, enabled=True):
    blocks = [fb.process(start + k, x[k:k + m], r[k:k + m], enabled=enabled) for k, m in split(len(x))]
    return (np.concatenate([b.command for b in blocks]), np.concatenate([b.displacement_term for b in blocks]),
            np.concatenate([b.velocity_term for b in blocks]), blocks)


def direct(x, r, g_d, g_v, n_d, n_v):
    """The law written out per sample; before the first sample the history is the first sample."""
    u = np.empty(len(x))
    for k in range(len(x)):
        u[k] = g_d * x[max(k - n_d, 0)] + g_v * r[max(k - n_v, 0)]
    return u


def test_command_equals_the_law_on_the_same_samples():
    x, r = stream()
    g_d, g_v = 3.0e7, -2500.0
    fb = DelayFeedback(H, g_d, g_v, displacement_delay=0.0023, velocity_delay=0.0007)
    assert fb.delay_samples == (23, 7)
    cmd, disp, vel, _ = run(fb, x, r, start=5000)
    want = direct(x, r, g_d, g_v, 23, 7)
    scale = np.abs(want).max()
    assert np.abs(cmd - want).max() <= 1e-12 * scale
    assert np.abs(disp + vel - want).max() <= 1e-12 * scale
    assert np.abs(disp - direct(x, r, g_d, 0.0, 23, 7)).max() <= 1e-12 * np.abs(disp).max()


def test_delays_are_exact_to_the_sample_and_rounding_is_reported():
    n = 400
    x, r = np.zeros(n), np.zeros(n)
    x[123] = 1e-6
    r[200] = 1e-3
    fb = DelayFeedback(H, 1.0e6, 10.0, displacement_delay=0.00173, velocity_delay=0.0009)   # 17.3 -> 17 samples
    assert fb.delay_samples == (17, 9)
    assert fb.realised_delays == pytest.approx((17 * H, 9 * H), abs=1e-18)
    assert fb.delay_rounding[0] == pytest.approx(-0.3 * H, rel=1e-9)
    assert fb.delay_rounding[1] == pytest.approx(0, abs=1e-15)
    _, disp, vel, _ = run(fb, x, r)
    assert np.flatnonzero(disp).tolist() == [123 + 17]
    assert np.flatnonzero(vel).tolist() == [200 + 9]
    assert disp[140] == pytest.approx(1.0) and vel[209] == pytest.approx(1e-2)


def test_history_before_the_stream_is_the_first_sample_and_a_gap_resets_it():
    x, r = stream(300)
    fb = DelayFeedback(H, 1.0, 0.0, displacement_delay=10 * H, velocity_delay=0.0)
    first = fb.process(0, x[:100], r[:100])
    assert np.all(first.displacement_term[:11] == x[0])          # k - 10 < 0: the first sample
    assert first.displacement_term[11] == x[1]
    assert not first.reset and fb.resets == 0
    gap = fb.process(150, x[150:300], r[150:300])                # samples 100..149 lost
    assert gap.reset and fb.resets == 1
    assert np.all(gap.displacement_term[:11] == x[150])          # a new history starts at the gap
    np.testing.assert_array_equal(gap.displacement_term[10:], x[150:290])


def test_washout_is_the_exact_high_pass_and_its_rate_the_filters_own_equation():
    """lsim integrates z' = w_c (x - z) exactly for an input linear between samples; s = x - z.
    The law then acts on s and s' = dte_rate - w_c s, and ignores a static deflection."""
    x, r = stream(2000)
    f_c = 20.0
    wc = 2 * math.pi * f_c
    g_d, g_v = 2.0e7, -1500.0
    fb = DelayFeedback(H, g_d, g_v, displacement_delay=0.0011, velocity_delay=0.0004, washout_hz=f_c)
    cmd, disp, vel, _ = run(fb, x, r)
    t = np.arange(len(x)) * H
    _, z, _ = signal.lsim((np.array([[-wc]]), np.array([[wc]]), np.array([[1.0]]), np.array([[0.0]])),
                          x, t, X0=[x[0]])
    s = x - z
    sdot = r - wc * s
    want = direct(s, sdot, g_d, g_v, 11, 4)
    assert np.abs(cmd - want).max() <= 1e-12 * np.abs(want).max()
    # the static deflection (1.2e-5 m, 10x the vibration) is gone: the mean of s decays to ~0
    assert abs(s[1000:].mean()) < 0.02 * np.abs(x - x.mean()).max()
    const = DelayFeedback(H, g_d, g_v, displacement_delay=0.0011, velocity_delay=0.0004, washout_hz=f_c)
    c_cmd, _, _, _ = run(const, np.full(500, 1.2e-5), np.zeros(500))
    assert np.abs(c_cmd).max() <= 1e-12 * g_d * 1.2e-5


def test_saturation_then_slew_rate_limit_per_sample():
    x, r = stream(1500)
    g_d, g_v, lim, rate = 4.0e7, -3000.0, 60.0, 2.0e5       # N, N/s: 20 N per sample
    fb = DelayFeedback(H, g_d, g_v, displacement_delay=0.0005, velocity_delay=0.0002, command_limit=lim,
                       rate_limit=rate)
    cmd, disp, vel, blocks = run(fb, x, r)
    raw = direct(x, r, g_d, g_v, 5, 2)
    want, prev, clipped = np.empty_like(raw), 0.0, 0
    for k, v in enumerate(raw):
        sat = min(lim, max(-lim, v))
        lo, hi = prev - rate * H, prev + rate * H
        w = min(hi, max(lo, sat))
        clipped += w != v
        want[k] = prev = w
    assert np.abs(cmd - want).max() <= 1e-12 * lim
    assert np.abs(cmd).max() <= lim and np.abs(np.diff(np.concatenate([[0.0], cmd]))).max() <= rate * H * (1 + 1e-12)
    assert sum(b.clipped for b in blocks) == clipped > 0 and fb.clipped_total == clipped
    assert any(b.saturated for b in blocks) and np.abs(raw).max() > lim        # the limits did act
    np.testing.assert_allclose(disp + vel, raw, rtol=0, atol=1e-12 * np.abs(raw).max())  # terms: unlimited


def test_disabled_commands_zero_and_enabling_uses_the_history_and_slews_from_zero():
    x, r = stream(600)
    fb = DelayFeedback(H, 2.0e7, 0.0, displacement_delay=0.003, velocity_delay=0.0, rate_limit=1.0e6)
    off = fb.process(0, x[:300], r[:300], enabled=False)
    assert np.all(off.command == 0) and not off.saturated
    on = fb.process(300, x[300:], r[300:], enabled=True)
    np.testing.assert_array_equal(on.displacement_term, 2.0e7 * x[270:570])    # 30 samples back, from the off block
    assert abs(on.command[0]) <= 1.0e6 * H * (1 + 1e-12)                        # slewing from 0


def test_a_non_finite_sample_rejects_the_block_and_resets():
    x, r = stream(200)
    fb = DelayFeedback(H, 1.0, 1.0, displacement_delay=5 * H, velocity_delay=5 * H)
    fb.process(0, x[:100], r[:100])
    bad = x[100:150].copy()
    bad[7] = np.nan
    out = fb.process(100, bad, r[100:150])
    assert out.rejected and np.all(out.command == 0) and fb.resets == 1
    nxt = fb.process(150, x[150:200], r[150:200])
    assert np.all(nxt.displacement_term[:6] == x[150])



def test_after_a_rejected_block_the_commands_slew_from_zero_the_value_the_actuator_was_sent():
    """A non-finite block is answered with zeros; the next block's commands start from 0 under the
    slew-rate limit (1 N a sample here), not from the command before the rejected block."""
    x, r = stream(300)
    fb = DelayFeedback(H, 2.0e7, 0.0, displacement_delay=0.0, velocity_delay=0.0, rate_limit=1.0e4)
    first = fb.process(0, x[:100], r[:100])
    assert first.command[-1] == pytest.approx(100.0)                  # slewed up 1 N a sample (target 240 N)
    bad = x[100:150].copy()
    bad[0] = np.nan
    assert np.all(fb.process(100, bad, r[100:150]).command == 0)
    after = fb.process(150, x[150:300], r[150:300])
    np.testing.assert_allclose(after.command[:5], [1.0, 2.0, 3.0, 4.0, 5.0], rtol=1e-12)


def test_the_law_counts_every_block_it_answered_and_each_history_reset():
    """A fresh law has answered 0 blocks; a block, a gap (history reset), a non-finite block (reset,
    commands zeroed) and an empty block are 4 blocks and 2 resets."""
    x, r = stream(200)
    fb = DelayFeedback(H, 1.0, 1.0, displacement_delay=5 * H, velocity_delay=5 * H)
    assert (fb.blocks, fb.resets) == (0, 0)
    fb.process(0, x[:50], r[:50])
    fb.process(80, x[80:130], r[80:130])                 # samples 50-79 never came
    bad = x[130:180].copy()
    bad[3] = np.inf
    fb.process(130, bad, r[130:180])
    fb.process(180, x[180:180], r[180:180])
    assert (fb.blocks, fb.resets) == (4, 2)

@pytest.mark.parametrize("kwargs, match", [
    (dict(sample_period=0.0), "sample_period"),
    (dict(displacement_delay=-1e-3), "displacement_delay"),
    (dict(command_limit=0.0), "command_limit"),
    (dict(washout_hz=math.nan), "washout_hz"),
    (dict(velocity_gain=math.inf), "velocity_gain"),
])
def test_bad_settings_are_refused(kwargs, match):
    args = dict(sample_period=H, displacement_gain=1.0, velocity_gain=1.0, displacement_delay=0.0,
                velocity_delay=0.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        DelayFeedback(**args)


def test_a_small_command_limit_is_a_limit_and_zero_delays_and_washout_are_settings():
    fb = DelayFeedback(H, 1.0, 0.0, displacement_delay=0.0, velocity_delay=0.0, washout_hz=0.0, command_limit=0.05)
    out = fb.process(0, np.array([0.01, 1.0, -1.0]), np.zeros(3))
    assert out.command == pytest.approx([0.01, 0.05, -0.05])           # clipped to +-0.05, not refused
    assert fb.delay_samples == (0, 0) and fb.washout_hz == 0.0
