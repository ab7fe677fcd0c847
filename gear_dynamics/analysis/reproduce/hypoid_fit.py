"""``reproduce hypoid-axle``: the unknowns (inertias, k0 law, mesh damping) fitted to the paper's band.

The paper's Table 1 values of I_p, I_g and c_m are lost in its text; the coexisting band (59-94 km/h)
is governed by the absolute mean stiffness, which the inertias set through the 613 Hz natural
frequency the paper states (issue 17). Fitted here by a grid search: both inertias scaled by ``s``
with k0 (and its harmonics) scaled by ``s`` as well, so the natural frequency stays 613 Hz; the mean
stiffness constant or following the load as k0 ~ T^e, anchored at 118 km/h (where the paper's
resonance is: hypoid_axle.HERTZ_ANCHOR_KMH); the mesh damping ratio. Each set is swept up and down
as the document's section 3.1 sweeps; the fit is the set whose band edges are nearest the paper's
(largest edge error smallest) among those that keep the DTE above the half backlash b (75 um) at the
62.5 km/h operating point on the way up, as the paper's Fig. 2 requires. The spread is every set
within TARGET_KMH of both edges.
"""
from __future__ import annotations

import copy
import itertools
import math

import numpy as np

SCALES = (1.5, 2.0, 2.5, 3.0)           # inertia (and k0) factor
EXPONENTS = (0.0, 1.0 / 3.0)            # k0 ~ T^e: constant, Hertzian
ZETAS = (0.03, 0.04, 0.05)              # mesh damping ratio (the model file: 0.05)
TARGET_KMH = 5.0                        # issue 17: band edges within 5 km/h of the paper's
OPERATING_KMH = 62.5
BACKLASH_UM = 75.0


def scaled(data: dict, scale: float, zeta: float) -> dict:
    """The model data with both inertias and the mesh stiffness (mean and harmonics) times ``scale``
    (the natural frequency unchanged) and the mesh damping ratio ``zeta``."""
    d = copy.deepcopy(data)
    for b in d["bodies"]:
        b["inertia"] = float(b["inertia"]) * scale
    st = d["meshes"][0]["stiffness"]
    st["mean"] = float(st["mean"]) * scale
    for h in st["harmonics"]:
        h["sin"] = float(h["sin"]) * scale
    d["meshes"][0]["damping"] = {"ratio": float(zeta)}
    return d


def _edge_error(band, paper) -> float:
    """Largest distance of the band's edges from the paper's (km/h); inf without exactly one band."""
    if len(band) != 1:
        return math.inf
    (lo, hi), (plo, phi) = band[0], paper
    return max(abs(lo - plo), abs(hi - phi))


def fit_band(data, source, vehicle, speeds, client, progress, paper=(59.0, 94.0), quick=False) -> dict:
    """Every grid set's band, impacts and DTE minimum at the operating point; the fit and its spread."""
    from gear_dynamics.analysis.reproduce import hypoid_axle as hyp
    from gear_dynamics.model.road_load import steady_torque
    tq = np.array([steady_torque(vehicle, v) for v in speeds])
    grid = itertools.product(SCALES[1:3] if quick else SCALES, EXPONENTS, ZETAS[:2] if quick else ZETAS)
    rows = []
    for scale, exponent, zeta in grid:
        d = scaled(data, scale, zeta)
        linked = hyp._load_dependent_stiffness(d, vehicle, tq, exponent=exponent) if exponent else ()
        res, by_t = hyp._hypoid_sweep(d, source, speeds, vehicle, client, progress, linked=linked)
        tab = hyp._branch_table(res, by_t)
        i = int(np.argmin(np.abs(tab["up"]["kmh"] - OPERATING_KMH)))
        rows.append({"scale": scale, "exponent": exponent, "zeta": zeta, "coexisting": tab["coexisting"],
                     "impacts_up": tab["ssi_up"], "dte_min_um_at_operating_point": float(tab["up"]["dte_min_um"][i]),
                     "edge_error_kmh": _edge_error(tab["coexisting"], paper)})
    ok = [r for r in rows if r["dte_min_um_at_operating_point"] > BACKLASH_UM]
    best = min(ok, key=lambda r: r["edge_error_kmh"]) if ok else None
    within = [r for r in ok if r["edge_error_kmh"] <= TARGET_KMH]
    return {"rows": rows, "best": best, "within": within}


def _law(e: float) -> str:
    return "constant" if e == 0 else f"T^{e:.3g}"


def fit_section(fit: dict, speeds, paper, hz_natural: float) -> str:
    """The document's section on the fit (Markdown)."""
    from gear_dynamics.analysis.reproduce.report import fmt_bands
    lines = "\n".join(
        f"| x{r['scale']:g} | {_law(r['exponent'])} | {r['zeta']:g} | {fmt_bands(r['coexisting'], 'km/h', 1)} | "
        f"{fmt_bands(r['impacts_up'], 'km/h', 1)} | {r['dte_min_um_at_operating_point']:.2f} | "
        f"{r['edge_error_kmh']:.1f} |" for r in fit["rows"])
    b, within = fit["best"], fit["within"]
    if b is None:
        verdict = "No set keeps the DTE above b at the operating point: no fit."
    else:
        span = lambda key: (min(r[key] for r in within), max(r[key] for r in within))  # noqa: E731
        spread = ("; within 5 km/h: " + ", ".join(
            f"x{r['scale']:g} / {_law(r['exponent'])} / {r['zeta']:g}" for r in within)
            + f" (inertia factor {span('scale')[0]:g}-{span('scale')[1]:g}, damping ratio "
            f"{span('zeta')[0]:g}-{span('zeta')[1]:g})") if within else "; no set within 5 km/h"
        verdict = (f"**Fitted**: inertias (and k0) x{b['scale']:g}, k0 {_law(b['exponent'])}, damping ratio "
                   f"{b['zeta']:g}: coexisting {fmt_bands(b['coexisting'], 'km/h', 1)} (the paper: {paper[0]:g}-"
                   f"{paper[1]:g}), edges within {b['edge_error_kmh']:.1f} km/h at the sweep's "
                   f"{speeds[1] - speeds[0]:g} km/h steps, DTE minimum {b['dte_min_um_at_operating_point']:.2f} um "
                   f"at {OPERATING_KMH:g} km/h{spread}. These are fitted values, not the paper's.")
    return f"""
The paper's Table 1 values of I_p, I_g and c_m are lost in its text; what it states: the 613 Hz natural
frequency ({hz_natural:.0f} Hz here) met by the mesh at 118 km/h, the 62.4 km/h operating point with the
DTE above b (Fig. 2), the coexisting band 59-94 km/h. The band follows the absolute mean stiffness, which
the inertias set through the natural frequency. Grid search (`analysis/reproduce/hypoid_fit.py`): both
inertias and k0 (with its harmonics) times a factor, so the natural frequency stays; k0 constant or
~ T^(1/3) anchored at 118 km/h; the mesh damping ratio. Each set swept up and down as above; a set
counts only if the DTE stays above b = {BACKLASH_UM:g} um at {OPERATING_KMH:g} km/h going up.

| inertias, k0 | k0 law | damping ratio | coexisting | impacts up | min DTE at {OPERATING_KMH:g} km/h (um) | \
largest edge error (km/h) |
|---|---|---|---|---|---|---|
{lines}

{verdict}
"""
