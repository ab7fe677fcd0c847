"""The generic right-hand side: one numba kernel for every model.

``rhs`` reads the compiled ModelArrays (see compiled.py), the state ``y``, the
block's drive inputs and the delay history, and writes ``dy`` plus per-line
outputs (DTE, DTE rate, mesh force, contact state) and per-feedback outputs.

Work arrays are passed in so the kernel never allocates.
"""
from __future__ import annotations

import math

from gear_dynamics.model.compiled import (
    BD_X,
    BD_Y,
    BD_Z,
    BRG_CLEAR,
    BRG_GAMMA,
    BRG_K,
    BRG_N,
    BRG_RATE,
    BRG_RATIO,
    BRG_Z,
    DIM_EOFF,
    DIM_H,
    DIM_NACT,
    DIM_NBRG,
    DIM_NDOF,
    DIM_NDRIVE,
    DIM_NFAULT,
    DIM_NFB,
    DIM_NLINE,
    DIM_NLOAD,
    DIM_NMESH,
    DIM_NTERM,
    DRIVE_SPEED,
    FB_ENABLED,
    FB_GD,
    FB_GV,
    FB_LIMIT,
    FB_TAUD,
    FB_TAUV,
    FT_NPROF,
    FT_OFF,
    FT_PHASE0,
    FT_SEVERITY,
    FT_SPAN,
    FT_START,
    FT_TEETH,
    LD_AMP,
    LD_C0,
    LD_C1,
    LD_COS,
    LD_FREQ,
    LD_ORDER,
    LD_PHASE,
    LD_SIN,
    LD_VALUE,
    LD_WREG,
    LOAD_CONSTANT,
    LOAD_HARMONIC_MESH,
    LOAD_HARMONIC_TIME,
    SER_COS,
    SER_MEAN,
)
from gear_dynamics.model.jit import jit_kernel

# integration status, returned by state_ok and the integrators (0 = ok)
STATUS_OK, STATUS_NONFINITE, STATUS_RUNAWAY, STATUS_UNDERFLOW, STATUS_BUDGET = range(5)
# line_out columns
OUT_DTE, OUT_RATE, OUT_FORCE, OUT_CONTACT = 0, 1, 2, 3
N_LINE_OUT = 4
# drv columns (one row per drive): value at DRV_T0, rate of change within the block, block start time
DRV_VALUE, DRV_RATE, DRV_T0 = 0, 1, 2
N_DRV = 3
# tv columns (one row per line term): coefficient a(Phi), da/dPhi
TV_A, TV_DA = 0, 1
# fb_out columns: command, displacement term, velocity term, signal s(t), signal rate s'(t), saturated
FBO_U, FBO_DISP, FBO_VEL, FBO_S, FBO_SDOT, FBO_SAT = 0, 1, 2, 3, 4, 5
N_FB_OUT = 6
# mesh values (mv) columns
MV_PHASE, MV_RATE, MV_K, MV_E, MV_DE = 0, 1, 2, 3, 4
N_MV = 5
# history meta: t_first, spacing, n_pushed, capacity
HM_T0, HM_H, HM_N, HM_CAP = 0, 1, 2, 3
# history components, hist[f, HIST_*, i]: the feedback signal s (a line's DTE or a DOF's position,
# read back by the displacement term) and its rate s' (read back by the velocity term)
HIST_DISP, HIST_VEL = 0, 1
# actuation array act[a] = (t of value 0, spacing, t of the current step's start, value 0, value 1, ...).
# Value k holds on [t0 + k dt, t0 + (k+1) dt) (zero-order hold). The value is chosen by the
# integrator step's START time, which the integrators write into ACT_TSTEP: a step's last RK4
# stage sits exactly on the next sample boundary and must still see the value of its own step.
ACT_T0, ACT_DT, ACT_TSTEP, ACT_V0 = 0, 1, 2, 3


@jit_kernel(inline="always")
def _series(coef, row, H, ws, m):
    """Value and d/dPhi of a packed series [mean, cos_1..H, sin_1..H] at mesh m's phase."""
    v = coef[row, SER_MEAN]
    d = 0.0
    for j in range(H):
        cj = ws[m, j]
        sj = ws[m, H + j]
        a = coef[row, SER_COS + j]
        b = coef[row, SER_COS + H + j]
        v += a * cj + b * sj
        d += (j + 1) * (b * cj - a * sj)
    return v, d


@jit_kernel(inline="always")
def tooth_fault_factor(prof, q, teeth, phase0, start, span, off, n_prof, severity):
    """Stiffness factor 1 - severity x profile(s) of a tooth fault at its gear's angle q (rad).

    The tooth phase u = teeth q + phase0 - start is reduced modulo one revolution (2 pi teeth);
    inside the window [0, span) the profile (n_prof uniform samples from prof[off]) is
    interpolated linearly, outside it the factor is 1. Arguments: ModelArrays.fault_par's columns.
    """
    rev = 2.0 * math.pi * teeth
    u = teeth * q + phase0 - start
    s = u - rev * math.floor(u / rev)
    if s >= span or s < 0.0:
        return 1.0
    x = s / span * (n_prof - 1.0)
    i = int(x)
    if i >= n_prof - 1:
        i = int(n_prof) - 2
    w = x - i
    j = int(off) + i
    return 1.0 - severity * ((1.0 - w) * prof[j] + w * prof[j + 1])


@jit_kernel(inline="always")
def mesh_fault_factor(M, m, y):
    """Product of the stiffness factors of mesh m's tooth faults (1.0 for a healthy mesh)."""
    g = 1.0
    for f in range(M.dims[DIM_NFAULT]):
        if M.fault_mesh[f] == m:
            g *= tooth_fault_factor(M.fault_prof, y[M.fault_dof[f]], M.fault_par[f, FT_TEETH],
                                    M.fault_par[f, FT_PHASE0], M.fault_par[f, FT_START], M.fault_par[f, FT_SPAN],
                                    M.fault_par[f, FT_OFF], M.fault_par[f, FT_NPROF], M.fault_par[f, FT_SEVERITY])
    return g


@jit_kernel(inline="always")
def mesh_phases(M, t, y, ws, mv, tv):
    """Evaluate every mesh's phase-periodic parameters and every term's coefficient once.

    mv[m] = (phase, phase rate, k(Phi) x tooth-fault factor, e(Phi), de/dPhi); ws[m] = cos/sin(j Phi);
    tv[term] = (coefficient a(Phi), da/dPhi).
    """
    n = M.dims[DIM_NDOF]
    H = M.dims[DIM_H]
    for m in range(M.dims[DIM_NMESH]):
        p = M.mesh_phase_dof[m]
        if p >= 0:
            ph = M.mesh_teeth[m] * y[p] + M.mesh_phase0[m]
            phd = M.mesh_teeth[m] * y[n + p]
        else:
            ph = M.mesh_freq[m] * t + M.mesh_phase0[m]
            phd = M.mesh_freq[m]
        mv[m, MV_PHASE] = ph
        mv[m, MV_RATE] = phd
        c1 = math.cos(ph)
        s1 = math.sin(ph)
        c = c1
        s = s1
        for j in range(H):
            ws[m, j] = c
            ws[m, H + j] = s
            c, s = c * c1 - s * s1, s * c1 + c * s1
        kv, _ = _series(M.mesh_k, m, H, ws, m)
        ev, de = _series(M.mesh_e, m, H, ws, m)
        if M.dims[DIM_NFAULT] > 0:
            kv *= mesh_fault_factor(M, m, y)
        mv[m, MV_K] = kv
        mv[m, MV_E] = ev
        mv[m, MV_DE] = de
    for tt in range(M.dims[DIM_NTERM]):
        if M.term_varies[tt]:
            a, da = _series(M.term_coef, tt, H, ws, M.term_mesh[tt])
            tv[tt, TV_A] = a
            tv[tt, TV_DA] = da
        else:
            tv[tt, TV_A] = M.term_coef[tt, SER_MEAN]
            tv[tt, TV_DA] = 0.0


@jit_kernel(inline="always")
def line_deflection(M, l, y, mv, tv):
    """(DTE, DTE rate, sum a*qdot) of line l; needs mv, tv filled by mesh_phases."""
    n = M.dims[DIM_NDOF]
    m = M.line_mesh[l]
    conv = 0.0
    rate_q = 0.0
    rate_a = 0.0
    for t in range(M.line_t0[l], M.line_t1[l]):
        d = M.term_dof[t]
        a = tv[t, TV_A]
        conv += a * y[d]
        rate_q += a * y[n + d]
        rate_a += tv[t, TV_DA] * y[d]
    efac = M.line_efac[l]
    te_rate = efac * mv[m, MV_DE] * mv[m, MV_RATE]
    k = M.line_int[l]
    if k >= 0:
        # integral DTE (hypoid paper eq. 5): s' = sum a qdot - e'
        return y[k], rate_q - te_rate, rate_q
    return conv - efac * mv[m, MV_E], rate_q + rate_a * mv[m, MV_RATE] - te_rate, rate_q


@jit_kernel(inline="always")
def apply_force(M, l, d, u, y, tv, Q, p_ext):
    """Add the generalised force u along mesh line l (through its coefficients, positive along
    +DTE) or, when l < 0, on DOF d; returns p_ext plus its power (feedback and actuation inputs)."""
    n = M.dims[DIM_NDOF]
    if l >= 0:
        for tt in range(M.line_t0[l], M.line_t1[l]):
            a = tv[tt, TV_A]
            Q[M.term_dof[tt]] += a * u
            p_ext += a * u * y[n + M.term_dof[tt]]
    else:
        Q[d] += u
        p_ext += u * y[n + d]
    return p_ext


@jit_kernel(inline="always")
def backlash(x, b):
    """Dead zone f_b(x) and the contact state (+1 drive flank, 0 separated, -1 back flank)."""
    if x > b:
        return x - b, 1.0
    if x < -b:
        return x + b, -1.0
    return 0.0, 0.0


@jit_kernel(inline="always")
def history_at(hist, hmeta, f, comp, tq, current):
    """Delay history of feedback f (comp HIST_DISP: s, HIST_VEL: s') at time tq, linear interpolation.

    Before the first stored sample the history is the constant initial function.
    """
    n_pushed = int(hmeta[HM_N])
    if n_pushed == 0:
        return current
    cap = int(hmeta[HM_CAP])
    x = (tq - hmeta[HM_T0]) / hmeta[HM_H]
    if x <= 0.0:
        return hist[f, comp, 0] if n_pushed <= cap else hist[f, comp, (n_pushed - cap) % cap]
    i = int(math.floor(x))
    last = n_pushed - 1
    if i >= last:
        return hist[f, comp, last % cap]
    first = n_pushed - cap if n_pushed > cap else 0
    if i < first:
        i = first
        x = float(first)
    w = x - i
    return (1.0 - w) * hist[f, comp, i % cap] + w * hist[f, comp, (i + 1) % cap]


@jit_kernel(inline="always")
def history_push(hist, hmeta, fb_out, t):
    """Append the feedback signals at time t (on the history's uniform grid)."""
    n_pushed = int(hmeta[HM_N])
    if n_pushed == 0:
        hmeta[HM_T0] = t
    cap = int(hmeta[HM_CAP])
    j = n_pushed % cap
    for f in range(hist.shape[0]):
        hist[f, HIST_DISP, j] = fb_out[f, FBO_S]
        hist[f, HIST_VEL, j] = fb_out[f, FBO_SDOT]
    hmeta[HM_N] = n_pushed + 1


@jit_kernel(inline="always")
def bearing_frame(M, b, t, y):
    """Element 0's direction (cos, sin of the cage angle), the pitch rotation between elements,
    and the bearing's DOFs / contact angle: what force and switching loops both need."""
    cage = M.brg_par[b, BRG_RATE] * t
    if M.brg_cage_dof[b] >= 0:
        cage += M.brg_par[b, BRG_RATIO] * y[M.brg_cage_dof[b]]
    z_el = int(M.brg_par[b, BRG_Z])
    ix = M.brg_dof[b, BD_X]
    ax = y[ix] if ix >= 0 else 0.0
    return (M.brg_dof[b, BD_Y], M.brg_dof[b, BD_Z], ix, z_el, math.cos(M.brg_par[b, BRG_GAMMA]),
            math.sin(M.brg_par[b, BRG_GAMMA]), ax, math.cos(cage), math.sin(cage),
            math.cos(2.0 * math.pi / z_el), math.sin(2.0 * math.pi / z_el))


@jit_kernel(inline="always")
def rhs(M, t, y, drv, act, hist, hmeta, ws, mv, tv, Q, dy, line_out, fb_out):
    """dy = f(t, y). drv[d] = (value at DRV_T0, rate, DRV_T0): drive inputs ramp linearly within a block;
    act[a] = actuation input a per sample (see ACT_*), held over each sample interval.

    Inlined at numba IR level into the integrator loops (one call site each): a
    real call passes ModelArrays (~45 array structs) by value, which cost about as
    much as the arithmetic of a small model (gear_pair: 1.5e6 -> 3.3e6 RK4 steps/s).
    """
    n = M.dims[DIM_NDOF]
    H = M.dims[DIM_H]
    e_off = M.dims[DIM_EOFF]
    for i in range(n):
        Q[i] = 0.0
    p_el = 0.0    # power into elastic elements
    p_d = 0.0     # power dissipated
    p_ext = 0.0   # power of loads, drives, feedback
    p_te = 0.0    # power of the transmission-error excitation

    # linear couplings (CSR): Q -= K q + C qdot
    for i in range(n):
        fk = 0.0
        for k in range(M.k_ptr[i], M.k_ptr[i + 1]):
            fk += M.k_val[k] * y[M.k_idx[k]]
        fc = 0.0
        for k in range(M.c_ptr[i], M.c_ptr[i + 1]):
            fc += M.c_val[k] * y[n + M.c_idx[k]]
        Q[i] -= fk + fc
        p_el += fk * y[n + i]
        p_d += fc * y[n + i]

    mesh_phases(M, t, y, ws, mv, tv)

    # meshes
    for l in range(M.dims[DIM_NLINE]):
        m = M.line_mesh[l]
        x, xd, aqd = line_deflection(M, l, y, mv, tv)
        fb, contact = backlash(x, M.line_b[l])
        k = M.line_kfac[l] * mv[m, MV_K]
        c = M.line_c[l]
        F = k * fb + c * xd
        for tt in range(M.line_t0[l], M.line_t1[l]):
            Q[M.term_dof[tt]] -= tv[tt, TV_A] * F
        ki = M.line_int[l]
        if ki >= 0:
            dy[ki] = xd
        p_el += k * fb * xd
        p_d += c * xd * xd
        p_te -= F * M.line_efac[l] * mv[m, MV_DE] * mv[m, MV_RATE]
        line_out[l, OUT_DTE] = x
        line_out[l, OUT_RATE] = xd
        line_out[l, OUT_FORCE] = F
        line_out[l, OUT_CONTACT] = contact

    # rolling-element bearings: F = sum K_b delta_i^n H(delta_i), elements at the cage angle
    for b in range(M.dims[DIM_NBRG]):
        iy, iz, ix, z_el, cg, sg, ax, ct, st, cp, sp = bearing_frame(M, b, t, y)
        fy = 0.0
        fz = 0.0
        fx = 0.0
        for i in range(z_el):   # element angles by the pitch rotation (cp, sp), no cos/sin per element
            if i > 0:
                ct, st = ct * cp - st * sp, st * cp + ct * sp
            d = (y[iy] * ct + y[iz] * st) * cg + ax * sg - M.brg_par[b, BRG_CLEAR]
            if d > 0.0:
                fe = M.brg_par[b, BRG_K] * (d * math.sqrt(d) if M.brg_par[b, BRG_N] == 1.5
                                            else d ** M.brg_par[b, BRG_N])
                fy += fe * cg * ct
                fz += fe * cg * st
                fx += fe * sg
        Q[iy] -= fy
        Q[iz] -= fz
        p_el += fy * y[n + iy] + fz * y[n + iz]
        if ix >= 0:
            Q[ix] -= fx
            p_el += fx * y[n + ix]

    # external loads
    for i in range(M.dims[DIM_NLOAD]):
        d = M.load_dof[i]
        lt = M.load_type[i]
        if lt == LOAD_CONSTANT:
            f = M.load_par[i, LD_VALUE]
        elif lt == LOAD_HARMONIC_MESH:
            m = M.load_mesh[i]
            o = int(M.load_par[i, LD_ORDER])
            if o <= H:   # cos(o Phi + psi) from the mesh's cos/sin table: no extra transcendental
                f = M.load_par[i, LD_AMP] * (ws[m, o - 1] * M.load_par[i, LD_COS]
                                             - ws[m, H + o - 1] * M.load_par[i, LD_SIN])
            else:
                f = M.load_par[i, LD_AMP] * math.cos(o * mv[m, MV_PHASE] + M.load_par[i, LD_PHASE])
        elif lt == LOAD_HARMONIC_TIME:
            f = M.load_par[i, LD_AMP] * math.cos(M.load_par[i, LD_FREQ] * t + M.load_par[i, LD_PHASE])
        else:  # road load, resistive: -(C0 sgn(w) + C1 w|w|), sgn regularised by tanh
            w = y[n + d]
            f = -(M.load_par[i, LD_C0] * math.tanh(w / M.load_par[i, LD_WREG]) + M.load_par[i, LD_C1] * w * abs(w))
        Q[d] += f
        p_ext += f * y[n + d]

    # torque drives
    for i in range(M.dims[DIM_NDRIVE]):
        if M.drive_mode[i] != DRIVE_SPEED:
            u = drv[i, DRV_VALUE] + drv[i, DRV_RATE] * (t - drv[i, DRV_T0])
            Q[M.drive_dof[i]] += u
            p_ext += u * y[n + M.drive_dof[i]]

    # delayed feedback: u = g_d s(t - tau_d) + g_v s'(t - tau_v), actuated through the same coefficients
    for f in range(M.dims[DIM_NFB]):
        l = M.fb_line[f]
        if l >= 0:
            s = line_out[l, OUT_DTE]
            sd = line_out[l, OUT_RATE]
        else:
            s = y[M.fb_dof[f]]
            sd = y[n + M.fb_dof[f]]
        fb_out[f, FBO_S] = s
        fb_out[f, FBO_SDOT] = sd
        ud = M.fb_par[f, FB_GD] * history_at(hist, hmeta, f, HIST_DISP, t - M.fb_par[f, FB_TAUD], s)
        uv = M.fb_par[f, FB_GV] * history_at(hist, hmeta, f, HIST_VEL, t - M.fb_par[f, FB_TAUV], sd)
        u = (ud + uv) * M.fb_par[f, FB_ENABLED]
        lim = M.fb_par[f, FB_LIMIT]
        sat = 0.0
        if u > lim:
            u = lim
            sat = 1.0
        elif u < -lim:
            u = -lim
            sat = 1.0
        fb_out[f, FBO_U] = u
        fb_out[f, FBO_DISP] = ud
        fb_out[f, FBO_VEL] = uv
        fb_out[f, FBO_SAT] = sat
        p_ext = apply_force(M, l, M.fb_dof[f], u, y, tv, Q, p_ext)

    # actuation inputs (damping actuators, a brake): value k acts on [t0 + k dt, t0 + (k+1) dt)
    n_act_v = act.shape[1] - ACT_V0
    for a_ in range(M.dims[DIM_NACT]):
        if n_act_v <= 0:
            break
        # the 1e-7 keeps a step that starts exactly on a sample boundary from reading the previous value
        kk = int(math.floor((act[a_, ACT_TSTEP] - act[a_, ACT_T0]) / act[a_, ACT_DT] + 1e-7))
        if kk < 0:
            kk = 0
        elif kk >= n_act_v:
            kk = n_act_v - 1
        p_ext = apply_force(M, M.act_line[a_], M.act_dof[a_], act[a_, ACT_V0 + kk], y, tv, Q, p_ext)

    # accelerations; prescribed-speed DOFs follow their drive, the reaction does work
    for i in range(n):
        pd = M.prescribed[i]
        if pd >= 0:
            w = drv[pd, DRV_VALUE] + drv[pd, DRV_RATE] * (t - drv[pd, DRV_T0])
            dy[i] = w
            dy[n + i] = drv[pd, DRV_RATE]
            reaction = drv[pd, DRV_RATE] / M.minv[i] - Q[i]
            p_ext += reaction * w
        else:
            dy[i] = y[n + i]
            dy[n + i] = Q[i] * M.minv[i]
    dy[e_off] = p_el
    dy[e_off + 1] = p_d
    dy[e_off + 2] = p_ext
    dy[e_off + 3] = p_te


@jit_kernel
def rhs_call(M, t, y, drv, act, hist, hmeta, ws, mv, tv, Q, dy, line_out, fb_out):
    """rhs as a real (not inlined) call, for the rare evaluations outside the step loop."""
    rhs(M, t, y, drv, act, hist, hmeta, ws, mv, tv, Q, dy, line_out, fb_out)


@jit_kernel(inline="always")
def event_values(M, t, y, ws, mv, tv, g):
    """Switching functions whose sign changes mark non-smooth points.

    Per mesh line: DTE - b and DTE + b (the two flanks); per bearing element:
    its deflection. Returns the number of entries written.
    """
    mesh_phases(M, t, y, ws, mv, tv)
    k = 0
    for l in range(M.dims[DIM_NLINE]):
        x, _, _ = line_deflection(M, l, y, mv, tv)
        g[k] = x - M.line_b[l]
        g[k + 1] = x + M.line_b[l]
        k += 2
    for b in range(M.dims[DIM_NBRG]):
        iy, iz, ix, z_el, cg, sg, ax, ct, st, cp, sp = bearing_frame(M, b, t, y)
        for i in range(z_el):
            if i > 0:
                ct, st = ct * cp - st * sp, st * cp + ct * sp
            g[k] = (y[iy] * ct + y[iz] * st) * cg + ax * sg - M.brg_par[b, BRG_CLEAR]
            k += 1
    return k


def n_events(arrays) -> int:
    return int(2 * arrays.dims[DIM_NLINE] + arrays.brg_par[:, BRG_Z].sum())


@jit_kernel(inline="always")
def set_step_start(act, t):
    """Tell the actuation inputs which step the next right-hand sides belong to (see ACT_TSTEP)."""
    for a in range(act.shape[0]):
        act[a, ACT_TSTEP] = t


@jit_kernel(inline="always")
def state_ok(M, y):
    """STATUS_OK if y is finite and inside the runaway limit, STATUS_NONFINITE, STATUS_RUNAWAY."""
    lim = M.runaway[0]
    for i in range(y.shape[0]):
        v = y[i]
        if not math.isfinite(v):
            return STATUS_NONFINITE
        if M.runaway_mask[i] and abs(v) > lim:
            return STATUS_RUNAWAY
    return STATUS_OK
