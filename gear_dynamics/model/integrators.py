"""Numba integration loops over the generic kernel: fixed-step RK4 and Dormand-Prince 5(4).

Both write samples on a uniform output grid and feed the delay history on a
uniform grid. Status codes: kernel.STATUS_* (ok, NaN/inf, runaway, step-size
underflow, step budget exhausted).

codegen.py compiles rk4_run, _dopri_stages and dopri_run again around a generated
right-hand side, from their source here (codegen._LOOPS), and imports the other names they
use from this module (codegen._SHARED): a new global used by those loops goes there too.
"""
from __future__ import annotations

import numpy as np

from gear_dynamics.model.compiled import DIM_EOFF, DIM_NFB
from gear_dynamics.model.jit import jit_kernel
from gear_dynamics.model.kernel import (  # noqa: F401  (STATUS_* re-exported for callers)
    HM_N,
    HM_T0,
    STATUS_BUDGET,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_RUNAWAY,
    STATUS_UNDERFLOW,
    event_values,
    history_push,
    rhs,
    rhs_call,
    set_step_start,
    state_ok,
)


@jit_kernel
def _record(k, t, y, line_out, fb_out, out_t, out_y, out_lines, out_fb):
    out_t[k] = t
    if out_y.shape[0] > 0:
        for i in range(y.shape[0]):
            out_y[k, i] = y[i]
    for i in range(line_out.shape[0]):
        for j in range(line_out.shape[1]):
            out_lines[k, i, j] = line_out[i, j]
    for i in range(fb_out.shape[0]):
        for j in range(fb_out.shape[1]):
            out_fb[k, i, j] = fb_out[i, j]


@jit_kernel
def rk4_run(M, y, t0, dt, n_steps, decim, drv, act, hist, hmeta,
            ws, mv, tv, Q, k, ytmp, line_out, fb_out, line_tmp, fb_tmp,
            out_t, out_y, out_lines, out_fb):
    """Advance y in place by n_steps of RK4; sample every ``decim`` steps (sample 0 at t0).

    k is (4, n_state) stage storage. Returns (status, steps taken, samples written, time reached).
    """
    ns = y.shape[0]
    push = M.dims[DIM_NFB] > 0
    n_samp = 0
    until_sample = 0    # a countdown, not step % decim: that is an integer division every step
    for step in range(n_steps):
        t = t0 + step * dt
        set_step_start(act, t)
        for stage in range(4):   # one rhs call site, so it is inlined once
            if stage == 0:
                for i in range(ns):
                    ytmp[i] = y[i]
            else:
                c = RK4_C[stage]
                for i in range(ns):
                    ytmp[i] = y[i] + c * dt * k[stage - 1, i]
            lo = line_out if stage == 0 else line_tmp
            fo = fb_out if stage == 0 else fb_tmp
            rhs(M, t + RK4_C[stage] * dt, ytmp, drv, act, hist, hmeta, ws, mv, tv, Q, k[stage], lo, fo)
            if stage == 0:
                if push:
                    history_push(hist, hmeta, fb_out, t)
                if until_sample == 0:
                    if n_samp < out_t.shape[0]:
                        _record(n_samp, t, y, line_out, fb_out, out_t, out_y, out_lines, out_fb)
                        n_samp += 1
                    until_sample = decim
                until_sample -= 1
        for i in range(ns):
            y[i] += dt / 6.0 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
        st = state_ok(M, y)
        if st != 0:
            return st, step + 1, n_samp, t + dt
    return STATUS_OK, n_steps, n_samp, t0 + n_steps * dt


RK4_C = np.array([0.0, 0.5, 0.5, 1.0])

# Dormand & Prince (1980) RK5(4)7M: stage times, the tableau (row 6 = the 5th-order
# weights: the last stage is f at the new point, first-same-as-last), and the error weights.
DP_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
DP_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0.0],
    [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
])
DP_E = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])


@jit_kernel(inline="always")
def _dopri_stages(M, t, y, h, drv, act, hist, hmeta, ws, mv, tv, Q, k, ytmp, y5, err,
                  line_tmp, fb_tmp):
    """Stages 2..7 from k[0] = f(t, y); y5 = 5th-order solution, err = y5 - y4; k[6] = f(t+h, y5)."""
    ns = y.shape[0]
    for stage in range(1, 7):   # one rhs call site, so it is inlined once
        for i in range(ns):
            acc = 0.0
            for j in range(stage):
                acc += DP_A[stage, j] * k[j, i]
            ytmp[i] = y[i] + h * acc
        if stage == 6:
            for i in range(ns):
                y5[i] = ytmp[i]
        rhs(M, t + DP_C[stage] * h, ytmp, drv, act, hist, hmeta, ws, mv, tv, Q, k[stage], line_tmp, fb_tmp)
    for i in range(ns):
        acc = 0.0
        for j in range(7):
            acc += DP_E[j] * k[j, i]
        err[i] = h * acc


# Dense output of the Dormand-Prince pair (Shampine 1986; the coefficients scipy's RK45
# uses): y(t + th h) = y + h sum_i k_i sum_j DP_P[i, j] th^(j+1), 4th order in th.
DP_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])


@jit_kernel
def _dense(y0, k, h, th, out):
    """4th-order continuous extension of the last Dormand-Prince step at fraction th."""
    b0 = b2 = b3 = b4 = b5 = b6 = 0.0
    p = th
    for j in range(4):
        b0 += DP_P[0, j] * p
        b2 += DP_P[2, j] * p
        b3 += DP_P[3, j] * p
        b4 += DP_P[4, j] * p
        b5 += DP_P[5, j] * p
        b6 += DP_P[6, j] * p
        p *= th
    for i in range(y0.shape[0]):
        out[i] = y0[i] + h * (b0 * k[0, i] + b2 * k[2, i] + b3 * k[3, i] + b4 * k[4, i]
                              + b5 * k[5, i] + b6 * k[6, i])


@jit_kernel
def _first_switch(M, t, y, k, h, g0, g1, g, ws, mv, tv, ytmp, n_g):
    """Fraction of [t, t+h] just past the earliest sign change of a switching function.

    Illinois (modified regula falsi) on each function that changed sign over the
    step, on the dense output, bisecting when an iteration does not halve the bracket.
    """
    tol = 1e-13 * (1.0 + abs(t)) / h
    first = 1.0
    for j in range(n_g):
        if (g0[j] > 0.0) == (g1[j] > 0.0):
            continue
        a = 0.0
        fa = g0[j]
        b = 1.0
        fb = g1[j]
        side = 0
        width = 1.0
        for it in range(80):
            if b - a <= tol or a >= first:
                break
            if it % 2 == 1 and (b - a) > 0.5 * width:
                c = 0.5 * (a + b)           # not shrinking fast enough: bisect
            else:
                c = (a * fb - b * fa) / (fb - fa) if fb != fa else 0.5 * (a + b)
                if not (a < c < b):
                    c = 0.5 * (a + b)
            if it % 2 == 0:
                width = b - a
            _dense(y, k, h, c, ytmp)
            event_values(M, t + c * h, ytmp, ws, mv, tv, g)
            fc = g[j]
            if (fc > 0.0) == (g0[j] > 0.0):
                a = c
                fa = fc
                if side == 1:
                    fb *= 0.5
                side = 1
            else:
                b = c
                fb = fc
                if side == -1:
                    fa *= 0.5
                side = -1
        if a < first and b < first:
            first = b
    return first


@jit_kernel
def dopri_run(M, y, t0, t_end, h, rtol, atol, h_max, h_min, max_steps, use_events,
              sample_dt, n_samples, hist_dt, drv, act, hist, hmeta,
              ws, mv, tv, Q, k, ytmp, y5, err, ysamp, dscratch, g0, g1, g2,
              line_out, fb_out, line_tmp, fb_tmp, out_t, out_y, out_lines, out_fb, counters):
    """Adaptive Dormand-Prince from t0 to t_end, optionally stepping onto switching points.

    Samples at t0 + i*sample_dt (i < n_samples) by the 4th-order dense output. Returns
    (status, time reached, last step size, samples written). counters: [accepted, rejected, events, rhs evaluations].
    """
    ns = y.shape[0]
    n_err = M.dims[DIM_EOFF]   # energy accumulators are not error-controlled
    push = M.dims[DIM_NFB] > 0
    t = t0
    set_step_start(act, t)
    rhs_call(M, t, y, drv, act, hist, hmeta, ws, mv, tv, Q, k[0], line_out, fb_out)
    counters[3] += 1
    n_samp = 0
    if n_samples > 0:
        _record(0, t, y, line_out, fb_out, out_t, out_y, out_lines, out_fb)
        n_samp = 1
    if push and hmeta[HM_N] == 0:
        history_push(hist, hmeta, fb_out, t)
    n_g = event_values(M, t, y, ws, mv, tv, g0) if use_events else 0
    steps = 0
    retake = False      # redo the last step shortened to end on a switching point
    last = False
    h_try = h
    en = 1.0
    while t < t_end - 1e-14 * (1.0 + abs(t_end)):
        if steps >= max_steps:
            return STATUS_BUDGET, t, h, n_samp
        if not retake:
            if h > h_max:
                h = h_max
            last = False
            if t + h >= t_end:
                h = t_end - t
                last = True
            h_try = h
        set_step_start(act, t)
        _dopri_stages(M, t, y, h_try, drv, act, hist, hmeta, ws, mv, tv, Q, k, ytmp, y5, err,
                      line_tmp, fb_tmp)
        counters[3] += 6
        if not retake:
            en = 0.0
            for i in range(n_err):
                sc = atol + rtol * max(abs(y[i]), abs(y5[i]))
                en += (err[i] / sc) ** 2
            en = np.sqrt(en / max(n_err, 1))
            if not np.isfinite(en):
                en = 1e10
            if en > 1.0:
                counters[1] += 1
                h *= max(0.2, 0.9 * en ** -0.2)
                if h < h_min:
                    return STATUS_UNDERFLOW, t, h, n_samp
                continue
        if use_events:
            n_g = event_values(M, t + h_try, y5, ws, mv, tv, g1)
            changed = False
            for j in range(n_g):
                if (g0[j] > 0.0) != (g1[j] > 0.0):
                    changed = True
                    break
            if changed and not retake:
                th = _first_switch(M, t, y, k, h_try, g0, g1, g2, ws, mv, tv, ytmp, n_g)
                counters[2] += 1
                if th < 1.0 - 1e-12:
                    # step onto (just past) the switching point instead: the next step starts on the far side
                    retake = True
                    h_try = th * h_try
                    last = False
                    continue
        steps += 1
        h_taken = h_try
        t_new = t + h_taken
        # outputs on the sample grid inside (t, t_new]
        while n_samp < n_samples:
            ts = t0 + n_samp * sample_dt
            if ts > t_new + 1e-12 * sample_dt:
                break
            _dense(y, k, h_taken, (ts - t) / h_taken, ysamp)
            set_step_start(act, ts)
            rhs_call(M, ts, ysamp, drv, act, hist, hmeta, ws, mv, tv, Q, dscratch, line_tmp, fb_tmp)
            counters[3] += 1
            _record(n_samp, ts, ysamp, line_tmp, fb_tmp, out_t, out_y, out_lines, out_fb)
            n_samp += 1
        if push:
            while True:
                th_ = hmeta[HM_T0] + hmeta[HM_N] * hist_dt
                if th_ > t_new:
                    break
                _dense(y, k, h_taken, (th_ - t) / h_taken, ysamp)
                set_step_start(act, th_)
                rhs_call(M, th_, ysamp, drv, act, hist, hmeta, ws, mv, tv, Q, dscratch, line_tmp, fb_tmp)
                counters[3] += 1
                history_push(hist, hmeta, fb_tmp, th_)
        for i in range(ns):
            y[i] = y5[i]
            k[0, i] = k[6, i]
        if act.shape[0] > 0:
            # k[6] = f(t_new) was taken with the step's own value; across a sample boundary the
            # first-same-as-last stage is stale: re-evaluate at the new step's start
            set_step_start(act, t_new)
            rhs_call(M, t_new, y, drv, act, hist, hmeta, ws, mv, tv, Q, k[0], line_tmp, fb_tmp)
            counters[3] += 1
        t = t_new if not last else t_end
        counters[0] += 1
        st = state_ok(M, y)
        if st != 0:
            return st, t, h, n_samp
        if use_events:
            for j in range(n_g):
                g0[j] = g1[j]
        if not retake:
            h = h * min(5.0, max(0.2, 0.9 * max(en, 1e-10) ** -0.2))
        retake = False
    return STATUS_OK, t, h, n_samp
