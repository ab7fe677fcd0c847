"""Primary resonance of the EV paper's controlled mesh equation by the method of multiple scales.

The equation (EV paper, the multi-scale section; x the dimensionless DTE, tau time)::

    x'' + c_a [2 zeta x' + (1 + kappa cos(w tau)) f(x)] = f0 + f cos(w tau)
                                                        + g_d x(tau - tau_d) + g_v x'(tau - tau_v)

with ``f(x) ~ rho1 x + rho2 x^3`` (the paper's polynomial stand-in for the backlash
function) and ``c_a = cos(alpha_n)``. Derivation here (first order, T0 = tau,
T1 = eps tau; damping, gains, kappa, f, rho2 and the detuning sigma = w - w0 of order
eps): about the static deflection x_s, the root of ``c_a f(x_s) - g_d x_s = f0``,
u = x - x_s obeys ``u'' + w0^2 u + a2 u^2 + a3 u^3 = ...`` with

    w0^2 = c_a (rho1 + 3 rho2 x_s^2),   a2 = 3 c_a rho2 x_s,   a3 = c_a rho2,
    F = f - kappa c_a f(x_s)            (the stiffness ripple times the static load),

and u = a cos(w tau - gamma). The solvability condition gives the averaged equations

    a'       = -mu a + F/(2 w0) sin(gamma)
    a gamma' = a (sigma - nu) - k_e a^3 + F/(2 w0) cos(gamma)

    mu  = zeta c_a + g_d sin(w0 tau_d)/(2 w0) - g_v cos(w0 tau_v)/2      (effective damping)
    nu  = -g_d cos(w0 tau_d)/(2 w0) - g_v sin(w0 tau_v)/2               (frequency shift)
    k_e = 3 a3/(8 w0) - 5 a2^2/(12 w0^3)                                 (backbone curvature)

(the delayed terms evaluated as u(T0 - tau) = a cos(w0 (T0 - tau) ...) at this order;
the quadratic term enters at second order through k_e, Nayfeh & Mook's form). Steady
states: the amplitude-frequency equation

    (mu a)^2 + a^2 (sigma - nu - k_e a^2)^2 = (F / (2 w0))^2,

and a steady state is stable iff mu > 0 and mu^2 + (sigma - nu - k_e a^2)(sigma - nu - 3 k_e a^2) > 0
(the Jacobian of the averaged equations: trace -2 mu, that determinant).

The paper's printed W1, W2, W3 and its inequality have the same structure with two
differences, kept visible in ``paper_form``: its W2 carries +g_d cos(w0 tau_d)/(2 w0)
(a positive delayed displacement gain on the right-hand side lowers the natural
frequency, so the shift is -g_d/(2 w0) without delay, as here), and its inequality
has 12 rho2 a^2 where the Jacobian gives 3 x 3 = 9.

``integrate_dde`` integrates the same equation directly (RK4 on a grid where the delays
are whole steps; the delayed values at half steps by cubic Hermite interpolation of the
stored x, x', x''), the independent check the tests compare the curves with.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class PrimaryResonance:
    zeta: float = 0.05
    rho1: float = 1.0
    rho2: float = 0.0
    f0: float = 0.0
    f: float = 0.1
    kappa: float = 0.0
    g_d: float = 0.0
    g_v: float = 0.0
    tau_d: float = 0.0
    tau_v: float = 0.0
    cos_alpha: float = 1.0

    def with_(self, **kw: float) -> PrimaryResonance:
        """This resonance with the named coefficients replaced (every field is a float)."""
        return replace(self, **kw)

    # -- the reduced coefficients ------------------------------------------------------------------------
    def static_deflection(self) -> float:
        """x_s: c_a (rho1 x + rho2 x^3) - g_d x = f0 (Newton from the linear value)."""
        c = self.cos_alpha
        k1 = c * self.rho1 - self.g_d
        x = self.f0 / k1 if k1 != 0 else 0.0
        for _ in range(50):
            g = c * (self.rho1 * x + self.rho2 * x ** 3) - self.g_d * x - self.f0
            dg = c * (self.rho1 + 3 * self.rho2 * x * x) - self.g_d
            step = g / dg
            x -= step
            if abs(step) < 1e-15 * max(1.0, abs(x)):
                break
        return x

    def omega0(self) -> float:
        xs = self.static_deflection()
        return math.sqrt(self.cos_alpha * (self.rho1 + 3 * self.rho2 * xs * xs))

    def forcing(self) -> float:
        xs = self.static_deflection()
        return self.f - self.kappa * self.cos_alpha * (self.rho1 * xs + self.rho2 * xs ** 3)

    def mu(self) -> float:
        w0 = self.omega0()
        return (self.zeta * self.cos_alpha + self.g_d * math.sin(w0 * self.tau_d) / (2 * w0)
                - self.g_v * math.cos(w0 * self.tau_v) / 2)

    def nu(self) -> float:
        w0 = self.omega0()
        return -self.g_d * math.cos(w0 * self.tau_d) / (2 * w0) - self.g_v * math.sin(w0 * self.tau_v) / 2

    def backbone(self) -> float:
        """k_e: sigma = nu + k_e a^2 is the backbone."""
        w0, xs, c = self.omega0(), self.static_deflection(), self.cos_alpha
        a2, a3 = 3 * c * self.rho2 * xs, c * self.rho2
        return 3 * a3 / (8 * w0) - 5 * a2 * a2 / (12 * w0 ** 3)

    # -- curves ------------------------------------------------------------------------------------------
    def peak(self) -> tuple[float, float]:
        """(sigma, a) of the resonance peak: a = |F| / (2 w0 mu) on the backbone (mu > 0)."""
        mu = self.mu()
        if not mu > 0:
            return math.nan, math.inf
        a = abs(self.forcing()) / (2 * self.omega0() * mu)
        return self.nu() + self.backbone() * a * a, a

    def detuning(self, a: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """The two detunings sigma_-(a) <= sigma_+(a) of amplitude a (NaN beyond the peak)."""
        a = np.asarray(a, float)
        mu, nu, ke = self.mu(), self.nu(), self.backbone()
        r = (self.forcing() / (2 * self.omega0())) ** 2 / (a * a) - mu * mu
        root = np.sqrt(np.where(r >= 0, r, np.nan))
        base = nu + ke * a * a
        return base - root, base + root

    def is_stable(self, sigma: npt.ArrayLike, a: npt.ArrayLike) -> np.ndarray:
        mu, nu, ke = self.mu(), self.nu(), self.backbone()
        s = np.asarray(sigma, float) - nu
        a2 = np.asarray(a, float) ** 2
        return (mu > 0) & (mu * mu + (s - ke * a2) * (s - 3 * ke * a2) > 0)

    def curve(self, n: int = 400, a_min_fraction: float = 0.02) -> ResponseCurve:
        """a(sigma) as one closed path: the left branch up to the peak and the right one back down."""
        _, a_peak = self.peak()
        if not math.isfinite(a_peak):
            raise ValueError("no bounded steady state: the effective damping mu is not positive "
                             f"(mu = {self.mu():.4g}); the delayed gains destabilise the equilibrium")
        # cluster points near the peak, where the two branches meet
        s = np.linspace(0.0, 1.0, n)
        a = a_peak * (a_min_fraction + (1 - a_min_fraction) * np.sin(0.5 * math.pi * s))
        a[-1] = a_peak * (1 - 1e-12)
        lo, hi = self.detuning(a)
        sigma = np.concatenate([lo, hi[::-1]])
        amp = np.concatenate([a, a[::-1]])
        return ResponseCurve(sigma, amp, self.is_stable(sigma, amp), self.omega0())

    def amplitude_at(self, sigma: float) -> np.ndarray:
        """Every steady amplitude at detuning sigma (1 or 3 roots), from the cubic in a^2."""
        mu, nu, ke = self.mu(), self.nu(), self.backbone()
        F2 = (self.forcing() / (2 * self.omega0())) ** 2
        s = sigma - nu
        # A = a^2: ke^2 A^3 - 2 s ke A^2 + (s^2 + mu^2) A - F2 = 0
        roots = np.roots([ke * ke, -2 * s * ke, s * s + mu * mu, -F2]) if ke != 0 else \
            np.array([F2 / (s * s + mu * mu)])
        A = np.real(roots[(np.abs(roots.imag) < 1e-9 * np.maximum(1, np.abs(roots.real))) & (roots.real > 0)])
        return np.sort(np.sqrt(A))


@dataclass
class ResponseCurve:
    sigma: np.ndarray
    a: np.ndarray
    stable: np.ndarray
    omega0: float


def paper_form(p: PrimaryResonance, a: npt.ArrayLike, sigma: npt.ArrayLike) -> np.ndarray:
    """Residual of the paper's printed amplitude-frequency equation (W1, W2, W3 as printed)."""
    w0, c = p.omega0(), p.cos_alpha
    a = np.asarray(a, float)
    W1 = (p.g_v * a * w0 * math.cos(w0 * p.tau_v) - p.g_d * a * math.sin(w0 * p.tau_d)) / (2 * w0)
    W2 = ((3 * p.rho2 * a ** 3 * c + 12 * p.rho2 * a * p.f0 ** 2 * c) / (8 * w0)
          + (p.g_d * a * math.cos(w0 * p.tau_d) - p.g_v * a * w0 * math.sin(w0 * p.tau_v)) / (2 * w0))
    W3 = (p.f - w0 ** 2 * p.kappa * p.f0 * c) / (2 * w0)
    return (a * p.zeta * c - W1) ** 2 + (a * sigma - W2) ** 2 - W3 ** 2


class DdeGrid(NamedTuple):
    """integrate_dde's time grid: the step, the delays in steps (0: no delay), the steps in all and recorded."""
    h: float
    lag_d: int
    lag_v: int
    n_total: int
    n_rec: int


def _dde_grid(p: PrimaryResonance, omega: float, transient_periods: int, record_periods: int,
              steps_per_period: int) -> DdeGrid:
    """A step near T / steps_per_period that makes the displacement delay (else the velocity delay) a whole
    number of steps; the other delay rounded to the nearest step."""
    T = 2 * math.pi / omega
    h = T / steps_per_period
    tau_ref = p.tau_d if p.tau_d > 0 else p.tau_v
    if tau_ref > 0:
        h = tau_ref / max(1, round(tau_ref / h))
    lag_d = max(1, round(p.tau_d / h)) if p.tau_d > 0 else 0
    lag_v = max(1, round(p.tau_v / h)) if p.tau_v > 0 else 0
    return DdeGrid(h, lag_d, lag_v, int(math.ceil((transient_periods + record_periods) * T / h)),
                   int(math.ceil(record_periods * T / h)))


def integrate_dde(p: PrimaryResonance, omega: float, *, transient_periods: int = 200, record_periods: int = 40,
                  steps_per_period: int = 128, x0: float | None = None) -> tuple[float, float]:
    """Direct integration of the delayed equation at frequency omega; (amplitude, mean) of x afterwards.

    Amplitude = half the peak-to-peak of x over the recorded periods. RK4 with a step h near
    T / steps_per_period chosen so the displacement delay is a whole number of steps (the velocity
    delay then rounds to the nearest step; equal delays, the paper's T/9 case, are both exact).
    The delayed values at the half steps come from cubic Hermite interpolation of the stored
    x, x', x''. The history before t = 0 is the constant x0 (default: the static deflection).
    """
    h, lag_d, lag_v, n_total, n_rec = _dde_grid(p, omega, transient_periods, record_periods, steps_per_period)
    c = p.cos_alpha
    xh = p.static_deflection() if x0 is None else float(x0)
    X, V, A = np.empty(n_total + 1), np.empty(n_total + 1), np.empty(n_total + 1)

    def past(i2: int) -> tuple[float, float]:
        """(x, v) at grid index i2 / 2 (a half index is a midpoint); the constant history before 0."""
        if i2 < 0:
            return xh, 0.0
        j, half = divmod(i2, 2)
        if not half:
            return X[j], V[j]
        return (0.5 * (X[j] + X[j + 1]) + h / 8 * (V[j] - V[j + 1]),
                0.5 * (V[j] + V[j + 1]) + h / 8 * (A[j] - A[j + 1]))

    def acc(t: float, x: float, v: float, i2: int) -> float:
        xd = past(i2 - 2 * lag_d)[0] if lag_d else x
        vd = past(i2 - 2 * lag_v)[1] if lag_v else v
        fx = p.rho1 * x + p.rho2 * x ** 3
        return (p.f0 + p.f * math.cos(omega * t) + p.g_d * xd + p.g_v * vd
                - c * (2 * p.zeta * v + (1 + p.kappa * math.cos(omega * t)) * fx))

    x, v = xh, 0.0
    X[0], V[0] = x, v
    A[0] = acc(0.0, x, v, 0)
    for i in range(n_total):
        t = i * h
        k1x, k1v = v, acc(t, x, v, 2 * i)
        k2x, k2v = v + h / 2 * k1v, acc(t + h / 2, x + h / 2 * k1x, v + h / 2 * k1v, 2 * i + 1)
        k3x, k3v = v + h / 2 * k2v, acc(t + h / 2, x + h / 2 * k2x, v + h / 2 * k2v, 2 * i + 1)
        k4x, k4v = v + h * k3v, acc(t + h, x + h * k3x, v + h * k3v, 2 * i + 2)
        x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        X[i + 1], V[i + 1] = x, v
        A[i + 1] = acc(t + h, x, v, 2 * i + 2)
    rec = X[-n_rec:]
    return 0.5 * float(rec.max() - rec.min()), float(rec.mean())
