"""The model-versus-rig verdict (analysis/rig_validation.compare) fails a wrong model.

Synthetic signals with known content: a measured DTE of three mesh harmonics (1.0, 0.4 and
0.15 um) on a 3 um mean with noise, and models that differ from it in one known way. The right
model passes; a model whose harmonics are 30 % too large or 30 % too small fails on the amplitude
error (0.30 either way: the error is relative to the measured amplitude), one 1.5 % off in
frequency fails on the frequency error, and one whose second harmonic wanders in phase fails on
coherence alone, with every other verdict passing.
"""
import math

import numpy as np
import pytest

from gear_dynamics.analysis.rig_validation import Signal, Thresholds, compare

FS, N, F_MESH = 10000.0, 10000, 230.0
T = np.arange(N) / FS
PHASE = 2 * np.pi * F_MESH * T
AMPLITUDES = (1e-6, 0.4e-6, 0.15e-6)


def dte(scale=1.0, seed=0, phase_walk=0.0, frequency_factor=1.0):
    """The three-harmonic DTE; ``phase_walk``: std (rad) of the per-sample random walk of harmonic 2's phase."""
    rng = np.random.default_rng(seed)
    ph = PHASE * frequency_factor
    walk = np.cumsum(rng.normal(0.0, phase_walk, N)) if phase_walk else 0.0
    return (scale * AMPLITUDES[0] * np.sin(ph) + scale * AMPLITUDES[1] * np.sin(2 * ph + 0.5 + walk)
            + scale * AMPLITUDES[2] * np.sin(3 * ph + 1.0) + 3e-6 + rng.normal(0.0, 0.02e-6, N))


@pytest.fixture(scope="module")
def measured():
    return Signal(T, dte(seed=1), PHASE, np.full(N, 2 * np.pi * F_MESH / 20), "dte")


def model(x):
    return Signal(T, x, PHASE, None, "dte")


def verdicts(res):
    out = {"correlation": res.time.verdict_correlation, "nrmse": res.time.verdict_nrmse}
    for h in res.frequency.harmonics:
        out.update({f"amplitude {h.order}": h.verdict_amplitude, f"frequency {h.order}": h.verdict_frequency,
                    f"coherence {h.order}": h.verdict_coherence})
    return out


def test_the_right_model_passes_every_verdict(measured):
    res = compare(measured, model(dte(seed=2)))
    assert res.verdict == "PASS"
    assert set(verdicts(res).values()) == {"PASS"} and len(res.frequency.harmonics) == 3
    fd = res.frequency
    assert fd.mesh_frequency_hz == pytest.approx(F_MESH, rel=1e-9)    # from the whole span of the mesh phase
    assert fd.resolution_hz == pytest.approx(FS / res.time.samples, rel=1e-12) and fd.applicable
    for h, a in zip(res.frequency.harmonics, AMPLITUDES):
        assert h.a_measured == pytest.approx(a, rel=0.01) and h.f_measured == pytest.approx(h.order * F_MESH, rel=1e-4)
        assert h.amplitude_error < 0.01 and h.coherence > 0.99


@pytest.mark.parametrize("scale", [1.3, 0.7])
def test_harmonics_30_percent_off_fail_on_an_amplitude_error_of_30_percent_either_way(measured, scale):
    res = compare(measured, model(dte(scale, seed=2)))
    assert res.verdict == "FAIL"
    for h in res.frequency.harmonics:
        assert h.amplitude_error == pytest.approx(0.30, abs=0.01)     # |A_model - A_measured| / A_measured
        assert h.a_model / h.a_measured == pytest.approx(scale, rel=0.01)
        assert h.verdict_amplitude == "FAIL" and h.verdict_frequency == "PASS" and h.verdict_coherence == "PASS"
    assert res.time.verdict_correlation == "PASS"      # the shape is right: only the amplitudes say it is wrong


def test_harmonics_20_percent_too_large_stay_within_the_25_percent_threshold(measured):
    res = compare(measured, model(dte(1.2, seed=2)))
    assert res.verdict == "PASS"
    assert [round(h.amplitude_error, 2) for h in res.frequency.harmonics] == [0.20, 0.20, 0.20]


def test_a_model_one_and_a_half_percent_off_in_frequency_fails_on_the_frequency_error(measured):
    res = compare(measured, model(dte(seed=2, frequency_factor=1.015)))
    assert res.verdict == "FAIL"
    for h in res.frequency.harmonics:
        assert h.frequency_error == pytest.approx(0.015, abs=0.001) and h.verdict_frequency == "FAIL"
        assert h.f_model / h.f_measured == pytest.approx(1.015, abs=0.001)


def test_harmonics_between_frequency_bins_are_read_to_three_percent_of_a_bin():
    """A mesh frequency of 230.37 Hz puts the harmonics 0.37, 0.74 and 0.11 of a 1 Hz bin past a bin:
    the peak between bins (a parabola through the log amplitudes of the Hann spectrum) reads each
    frequency to 0.03 Hz (1.7 % of a bin measured) and, there, each amplitude to 0.4 % (0.25 %)."""
    factor = 230.37 / F_MESH
    x = Signal(T, dte(seed=1, frequency_factor=factor), PHASE * factor, None, "dte")
    res = compare(x, model(dte(seed=2, frequency_factor=factor)))
    assert res.verdict == "PASS" and len(res.frequency.harmonics) == 3
    for h, a in zip(res.frequency.harmonics, AMPLITUDES):
        assert h.f_measured == pytest.approx(h.order * 230.37, abs=0.03)
        assert h.a_measured == pytest.approx(a, rel=0.004)


@pytest.mark.parametrize("lag", [12.3, -499.3, 499.3])
def test_the_models_delay_is_found_to_a_tenth_of_a_sample_up_to_the_end_of_the_search_range(lag):
    """A broadband signal (40 incommensurate tones) and the model the same signal ``lag`` samples
    later: the delay is found between samples (measured within 0.08 sample), the lags next to the
    +-0.05 s (+-500 samples) search range's ends included."""
    from gear_dynamics.analysis.rig_validation import find_delay
    rng = np.random.default_rng(5)
    f, p = rng.uniform(5.0, 300.0, 40), rng.uniform(0.0, 2 * np.pi, 40)

    def x(t):
        return np.sum(np.sin(2 * np.pi * f[:, None] * t + p[:, None]) / np.sqrt(f[:, None]), axis=0)
    delay = find_delay(Signal(T, x(T), None, None, "dte"), Signal(T, x(T - lag / FS), None, None, "dte"), 0.05)
    assert delay * FS == pytest.approx(lag, abs=0.1)


@pytest.mark.parametrize("lag", [0.06, -0.2])
def test_a_model_delayed_beyond_the_search_range_is_found_at_its_end_not_past_it(lag):
    """A smooth step and the model the same step ``lag`` s later, beyond the +-0.05 s range: the
    correlation still rises towards the range's end, and the delay reported is that end, 500 samples
    exactly (no parabola through a peak that is not one)."""
    from gear_dynamics.analysis.rig_validation import find_delay

    def x(t):
        return np.tanh((t - 0.5) / 0.01)
    delay = find_delay(Signal(T, x(T), None, None, "dte"), Signal(T, x(T - lag), None, None, "dte"), 0.05)
    assert delay * FS == pytest.approx(math.copysign(500.0, lag), abs=1e-6)


def test_an_nrmse_equal_to_its_limit_passes():
    """The NRMSE verdict is 'at most max_nrmse' (the report prints '<='): a square wave of +-1 and the
    model +-1.5, not shifted (max_delay_s 0: no search), have an NRMSE of exactly 0.5 in binary floats;
    it passes a 0.5 limit and fails one a step of the float below it."""
    t = np.arange(64) * 1e-3
    x = np.where(np.arange(64) % 8 < 4, 1.0, -1.0)
    for limit, verdict in ((0.5, "PASS"), (np.nextafter(0.5, 0.0), "FAIL")):
        res = compare(Signal(t, x), Signal(t, 1.5 * x), Thresholds(max_nrmse=limit, max_delay_s=0.0))
        assert (res.time.delay_s, res.time.nrmse, res.time.verdict_nrmse) == (0.0, 0.5, verdict)


def test_the_reports_figures_get_the_measurement_and_the_model(measured):
    """The traces the report draws (time domain, spectra, coherence) are the measured samples over the
    compared window and the delay-aligned model, here one 30 % too large: not one of them twice."""
    res = compare(measured, model(dte(1.3, seed=2)))
    keep = np.isin(measured.t, res._t)
    assert keep.sum() == len(res._t) > 0.9 * N and np.array_equal(res._measured, measured.x[keep])
    assert np.std(res._model) / np.std(res._measured) == pytest.approx(1.3, rel=0.02)


@pytest.mark.parametrize("snr, judged", [(5.5, True), (4.5, False)])
def test_a_harmonic_is_judged_from_five_times_the_spectrums_median(snr, judged):
    """By default a harmonic is compared once its amplitude is 5 x the median of the measured
    amplitude spectrum (the noise floor); weaker, its verdicts are n/a (noise would decide them)."""
    from gear_dynamics.analysis.plots import amplitude_spectrum
    rng = np.random.default_rng(4)
    base = AMPLITUDES[0] * np.sin(PHASE) + AMPLITUDES[1] * np.sin(2 * PHASE + 0.5)
    noise = rng.normal(0.0, 0.02e-6, N)
    w = np.hanning(N)                                    # the noise's own line at 3 x the mesh frequency taken out,
    z = np.sum(w * noise * np.exp(-3j * PHASE)) / np.sum(w)      # so the harmonic's amplitude is the one set
    noise -= 2 * np.real(z * np.exp(3j * PHASE))
    floor = float(np.median(amplitude_spectrum(T, base + noise)[1][1:]))
    third = snr * floor * np.sin(3 * PHASE + 1.0)
    x = Signal(T, base + third + noise, PHASE, None, "dte")
    res = compare(x, model(base + third + rng.normal(0.0, 0.02e-6, N)))
    h3 = res.frequency.harmonics[2]
    assert h3.a_measured == pytest.approx(snr * floor, rel=0.05) and h3.judged == judged
    assert (h3.verdict_amplitude == "n/a") == (not judged)


def test_an_incoherent_harmonic_alone_fails_the_verdict(measured):
    res = compare(measured, model(dte(seed=2, phase_walk=0.01)))
    v = verdicts(res)
    assert v.pop("coherence 2") == "FAIL"
    assert set(v.values()) == {"PASS"}           # amplitudes, frequencies, correlation and NRMSE all pass
    h2 = res.frequency.harmonics[1]
    assert h2.coherence < 0.8 and h2.amplitude_error < 0.05
    assert res.verdict == "FAIL"


def test_a_speed_spread_makes_the_frequency_verdicts_not_applicable(measured):
    w = np.linspace(0.9, 1.1, N) * 2 * np.pi * F_MESH / 20          # 20 % spread of the pinion speed
    spread = Signal(T, measured.x, PHASE, w, "dte")
    res = compare(spread, model(dte(1.2, seed=2)))
    assert not res.frequency.applicable and "spreads by 20.0 %" in res.frequency.note
    assert {h.verdict_amplitude for h in res.frequency.harmonics} == {"n/a"}
    time_verdicts = {res.time.verdict_correlation, res.time.verdict_nrmse, res.time.verdict_noise}
    assert res.verdict == ("FAIL" if "FAIL" in time_verdicts else "PASS")   # the time domain alone decides
    assert compare(spread, model(dte(seed=2))).verdict == "PASS"
    assert math.isclose(res.frequency.speed_spread, 0.2, rel_tol=1e-3)


def test_the_discarded_start_ends_on_the_first_sample_kept(measured):
    res = compare(measured, model(dte(seed=2)), discard_s=0.1)      # t = 0.1 s is a sample: it is kept
    assert res.time.t_start == pytest.approx(0.1, abs=1e-12)
    assert res.time.samples >= N - 1000 - 1 and res.verdict == "PASS"


def test_the_mesh_frequency_is_the_mean_over_the_compared_window(measured):
    """A run-up from 228 to 232 Hz (1.7 % speed spread): the reported mesh frequency is the phase
    advance over the compared samples (from the first kept one to the last) over their time span."""
    f = 228.0 + 4.0 * T / T[-1]
    ph = 2 * np.pi * np.cumsum(f) / FS
    runup = Signal(T, measured.x, ph, 2 * np.pi * f / 20, "dte")
    res = compare(runup, model(dte(seed=2)), discard_s=0.2)
    i0, i1 = np.searchsorted(T, [res.time.t_start, res.time.t_end])
    assert (T[i0], T[i1]) == (res.time.t_start, res.time.t_end) and res.time.t_start == pytest.approx(0.2)
    expected = (ph[i1] - ph[i0]) / (2 * np.pi * (T[i1] - T[i0]))
    assert res.frequency.mesh_frequency_hz == pytest.approx(expected, rel=1e-9)
    assert abs(expected - 230.0) > 0.2          # not the whole record's 230 Hz: the window's own


def test_the_verdicts_do_not_depend_on_the_time_scale(measured):
    """The same signals 1000 times slower (a mesh frequency of 0.23 Hz, 10 samples a second): the
    frequency verdicts still apply and a model 30 % too large still fails on its amplitudes."""
    slow = Signal(T * 1000, measured.x, PHASE, measured.pinion_speed / 1000, "dte")
    th = Thresholds(max_delay_s=50.0)
    right = compare(slow, Signal(T * 1000, dte(seed=2), PHASE, None, "dte"), th)
    assert right.frequency.applicable and right.frequency.mesh_frequency_hz == pytest.approx(F_MESH / 1000)
    assert right.verdict == "PASS" and len(right.frequency.harmonics) == 3
    wrong = compare(slow, Signal(T * 1000, dte(1.3, seed=2), PHASE, None, "dte"), th)
    assert wrong.verdict == "FAIL" and {h.verdict_amplitude for h in wrong.frequency.harmonics} == {"FAIL"}


def slow_sine(n=2000, fs=1000.0):
    t = np.arange(n) / fs
    return t, np.sin(2 * np.pi * 23.0 * t) + 0.01 * np.random.default_rng(0).normal(size=n)


def test_sixteen_samples_left_after_the_discarded_start_are_compared_and_fifteen_refused():
    from gear_dynamics.analysis.rig_validation import ValidationError
    t, x = slow_sine()
    measured, same = Signal(t, x, 2 * np.pi * 23.0 * t, None, "dte"), Signal(t, x, None, None, "dte")
    assert compare(measured, same, discard_s=t[-16] - 1e-9).time.samples == 16
    with pytest.raises(ValidationError, match="only 15 samples after discarding"):
        compare(measured, same, discard_s=t[-15] - 1e-9)


def test_the_noise_level_needs_64_samples():
    from gear_dynamics.analysis.rig_validation import noise_level
    _, x = slow_sine()
    assert noise_level(x[:64], 1e-3) > 0 and math.isnan(noise_level(x[:63], 1e-3))


def test_the_noise_level_reads_the_white_noise_past_a_disturbance_filling_the_top_of_its_band():
    """The median over 0.6-1 x Nyquist (as the report states it) is robust to a disturbance covering
    less than half of that band: white noise of 1e-7 plus noise 10 x as large between 0.83 and 1 x
    Nyquist (43 % of the band; what aliased content near Nyquist looks like) still reads 1e-7 within
    10 %; a band from 0.72 x Nyquist would be 61 % disturbed and read the disturbance."""
    from gear_dynamics.analysis.rig_validation import noise_level
    n, noise = 1 << 17, 1e-7
    rng = np.random.default_rng(3)
    spectrum = np.fft.rfft(rng.normal(0.0, noise, n))
    spectrum[np.fft.rfftfreq(n) < 0.83 * 0.5] = 0.0           # rfftfreq: cycles a sample, Nyquist 0.5
    x = rng.normal(0.0, noise, n) + 10.0 * np.fft.irfft(spectrum, n)
    assert noise_level(x, 1e-4) == pytest.approx(noise, rel=0.1)


def test_the_gap_note_counts_seconds_from_the_first_measured_sample():
    t, x = slow_sine()
    tg, xg = np.concatenate([t[:500], t[600:]]), np.concatenate([x[:500], x[600:]])     # 0.5 .. 0.6 s missing
    res = compare(Signal(tg, xg, 2 * np.pi * 23.0 * tg, None, "dte"), Signal(t, x, None, None, "dte"))
    assert res.info["measured gaps"].endswith("compared the longest gap-free part, 0.600 .. 1.999 s of 1.999 s")
    assert res.time.t_start == pytest.approx(0.6) and res.time.samples == 1400


@pytest.mark.parametrize("step, gap", [(1.4, False), (1.6, True)])
def test_a_step_over_one_and_a_half_sample_periods_is_a_gap(step, gap):
    t, x = slow_sine()
    tj = np.where(np.arange(len(t)) >= 1200, t + (step - 1.0) * 1e-3, t)     # one step of `step` periods
    res = compare(Signal(tj, x, 2 * np.pi * 23.0 * tj, None, "dte"), Signal(tj, x, None, None, "dte"))
    assert ("measured gaps" in res.info) == gap and res.time.samples == (1200 if gap else 2000)


def test_a_step_of_exactly_one_and_a_half_sample_periods_is_no_gap():
    """The gap rule is 'more than 1.5 periods': at a binary sample period (2^-10 s) a step of exactly
    1.5 periods is representable, and it is still one gap-free signal."""
    h = 2.0 ** -10
    _, x = slow_sine(fs=1.0 / h)
    tj = np.arange(2000) * h + np.where(np.arange(2000) >= 1200, 0.5 * h, 0.0)
    assert np.max(np.diff(tj)) == 1.5 * h
    res = compare(Signal(tj, x, 2 * np.pi * 23.0 * tj, None, "dte"), Signal(tj, x, None, None, "dte"))
    assert "measured gaps" not in res.info and res.time.samples == 2000


def test_a_signal_needs_sixteen_finite_samples():
    from gear_dynamics.analysis.rig_validation import ValidationError
    t, x = slow_sine(16)
    assert len(Signal(t, x).t) == 16
    with pytest.raises(ValidationError, match="15 samples, need at least 16"):
        Signal(t[:15], x[:15], name="dte")
    x[3] = np.nan
    with pytest.raises(ValidationError, match="1 non-finite samples"):
        Signal(t, x, name="dte")


@pytest.mark.parametrize("longest", [1024, 1023])
def test_a_gap_free_part_of_1024_samples_is_compared_and_1023_refused(longest):
    from gear_dynamics.analysis.rig_validation import ValidationError
    t, x = slow_sine(longest + 300)
    keep = np.r_[0:200, 300:longest + 300]                  # 200 samples, a 0.1 s gap, then `longest`
    measured, model_ = Signal(t[keep], x[keep], 2 * np.pi * 23.0 * t[keep], None, "dte"), Signal(t, x)
    if longest == 1024:
        assert compare(measured, model_).time.samples == 1024
    else:
        with pytest.raises(ValidationError, match="no gap-free part has 1024 samples"):
            compare(measured, model_)
