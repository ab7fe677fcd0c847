"""Accuracy of the series Lyapunov estimate (Rosenstein) on the Lorenz system, over many trajectories.

    .venv/bin/python bench/bench_lyapunov_series.py [--trajectories 40] [--fits 0.1:0.6,0.2:0.6]

One trajectory is one realisation: the last bit of the integrator decides which, so a user's
estimate is a draw from the estimator's spread. This prints, per fit range of the divergence
curve (FIT_LOW:FIT_HIGH, fractions of its rise), the mean, standard deviation, extremes and the
count outside 0.906 +/- 0.1 of the estimate from the x series of Lorenz (10, 28, 8/3): starts
drawn around (0, 0, 20) with a fixed seed, solve_ivp RK45 at rtol = atol = 1e-9, a sample every
0.01, 100 time units kept after 50 of transient (the series of test_analysis_chaos.py). The
reference 0.906 is Sprott's (Wolf et al. 1985 give 0.90).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import gear_dynamics.analysis.lyapunov_series as series  # noqa: E402

LORENZ_LARGEST = 0.906
DT = 0.01


def lorenz_x(start) -> np.ndarray:
    def rhs(t, s):
        x, y, z = s
        return [10.0 * (y - x), x * (28.0 - z) - y, x * y - 8.0 / 3.0 * z]
    sol = solve_ivp(rhs, (0.0, 150.0), start, t_eval=np.arange(0.0, 150.0, DT), rtol=1e-9, atol=1e-9)
    return sol.y[0][int(50.0 / DT):]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trajectories", type=int, default=40)
    ap.add_argument("--fits", default="0.1:0.6,0.2:0.6", help="FIT_LOW:FIT_HIGH pairs, comma separated")
    ap.add_argument("--seed", type=int, default=7)
    a = ap.parse_args(argv)
    try:
        fits = [tuple(float(v) for v in f.split(":")) for f in a.fits.split(",")]
        if not all(len(f) == 2 and 0 <= f[0] < f[1] <= 1 for f in fits):
            raise ValueError
    except ValueError:
        print(f"bench_lyapunov_series: --fits {a.fits!r}: expected LOW:HIGH pairs with 0 <= LOW < HIGH <= 1",
              file=sys.stderr)
        return 2
    starts = np.random.default_rng(a.seed).normal(0.0, 5.0, (a.trajectories, 3)) + [0.0, 0.0, 20.0]
    xs = [lorenz_x(s) for s in starts]
    print(f"Lorenz x series, {len(xs)} trajectories of 100 time units, reference {LORENZ_LARGEST}; "
          f"the estimator's fit in use: {series.FIT_LOW}:{series.FIT_HIGH}")
    print(f"{'fit':>9} {'mean':>7} {'std':>6} {'min':>6} {'max':>6}  outside +/-0.1")
    saved = series.FIT_LOW, series.FIT_HIGH
    try:
        for lo, hi in fits:
            series.FIT_LOW, series.FIT_HIGH = lo, hi
            lam = np.array([series.largest_lyapunov(x, DT).exponent for x in xs])
            print(f"{lo:>4g}:{hi:<4g} {lam.mean():7.3f} {lam.std():6.3f} {lam.min():6.3f} {lam.max():6.3f}  "
                  f"{int(np.sum(np.abs(lam - LORENZ_LARGEST) > 0.1))} of {len(lam)}")
    finally:
        series.FIT_LOW, series.FIT_HIGH = saved
    return 0


if __name__ == "__main__":
    sys.exit(main())
