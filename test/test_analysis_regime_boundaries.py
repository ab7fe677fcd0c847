"""Where the contact regime and the order spectrum change their answer: a regime needs MORE than
0.1 % of the window's samples in a state (exactly 0.1 % is a graze), the codes are the messages'
constants, and an order spectrum needs 16 samples and one whole cycle, no more."""
import math

import numpy as np

from gear_dynamics.analysis import contact_regime as cr
from gear_dynamics.analysis.order_spectrum import order_spectrum


def window(n=10000, back=0, separated=0):
    c = np.full(n, cr.CONTACT_DRIVE_SIDE)
    c[:back] = cr.CONTACT_BACK_SIDE
    c[back:back + separated] = cr.CONTACT_SEPARATED
    return c


def test_a_regime_needs_more_than_a_tenth_of_a_percent_of_the_samples():
    assert cr.contact_regime(window(back=10)).regime == cr.REGIME_NO_IMPACT     # 0.1 % on the back flank: a graze
    assert cr.contact_regime(window(back=10)).back_side_fraction == 1e-3
    assert cr.contact_regime(window(back=11)).regime == cr.REGIME_DOUBLE_SIDED
    assert cr.contact_regime(window(separated=10)).regime == cr.REGIME_NO_IMPACT
    assert cr.contact_regime(window(separated=11)).regime == cr.REGIME_SINGLE_SIDED
    assert cr.contact_regime([]).regime == cr.REGIME_UNKNOWN and cr.contact_regime([]).name == "unknown"


def test_the_codes_are_the_messages_constants():
    from gear_dynamics_msgs.msg import MeshAnalysis, MeshStateBlock
    assert (cr.REGIME_UNKNOWN, cr.REGIME_NO_IMPACT, cr.REGIME_SINGLE_SIDED, cr.REGIME_DOUBLE_SIDED) == (
        MeshAnalysis.REGIME_UNKNOWN, MeshAnalysis.REGIME_NO_IMPACT, MeshAnalysis.REGIME_SINGLE_SIDED,
        MeshAnalysis.REGIME_DOUBLE_SIDED)
    assert (cr.CONTACT_BACK_SIDE, cr.CONTACT_SEPARATED, cr.CONTACT_DRIVE_SIDE) == (
        MeshStateBlock.CONTACT_BACK_SIDE, MeshStateBlock.CONTACT_SEPARATED, MeshStateBlock.CONTACT_DRIVE_SIDE)


def test_sixteen_samples_and_one_and_a_half_cycles_make_a_spectrum():
    phi = np.linspace(0.0, 3 * math.pi, 16)            # 1.5 mesh cycles in 16 samples
    s = order_spectrum(np.cos(phi), phi, 1e-3)
    assert len(s.orders) > 0 and s.revolutions == 1.0
    assert len(order_spectrum(np.cos(phi[:15]), phi[:15], 1e-3).orders) == 0
    stalled = np.concatenate([phi, np.full(3, phi[-1])])  # a phase that stops: the 16 advancing samples are kept
    assert order_spectrum(np.cos(stalled), stalled, 1e-3).revolutions == 1.0


def test_the_direction_of_rotation_is_the_phases_net_advance_over_the_window():
    """A phase that runs forward 30 cycles in 600 samples, then back in 400 to just past its start
    (0.05 rad, less than one sample's advance of 0.31 rad), has advanced over the window: its spectrum
    is the forward run's; one ending just before its start (-0.05 rad) is the mirrored backward run's."""
    fwd = np.linspace(0.0, 60 * math.pi, 600)
    for end, run, sign in ((0.05, slice(0, 600), 1.0), (-0.05, slice(599, None), -1.0)):
        phi = np.concatenate([fwd, np.linspace(fwd[-1], end, 401)[1:]])
        x = np.cos(3 * phi)
        got, want = order_spectrum(x, phi, 1e-3), order_spectrum(x[run], sign * phi[run], 1e-3)
        assert got.revolutions == want.revolutions >= 29 and len(want.amplitudes) == len(x[run]) // 2 + 1
        np.testing.assert_array_equal(got.amplitudes, want.amplitudes)
