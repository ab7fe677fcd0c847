"""Stability maps: the file format, band lookup, the unstable-band look-ahead, the CLI that writes
them, and the default map shipped for the demo model."""
import subprocess
import sys

import pytest

from gear_dynamics.analysis.stability_map import (
    RAD_S_PER_RPM,
    Band,
    StabilityMap,
    bands_from_points,
    read_stability_map,
    resolve_map_path,
    write_stability_map,
)
from gear_dynamics.errors import ConfigError

RPM = RAD_S_PER_RPM


def demo_map():
    return StabilityMap("amt_two_speed", "first", (
        Band(1000 * RPM, 2000 * RPM, "NI", "stable", 1, "period-1, no impact"),
        Band(2000 * RPM, 2500 * RPM, "SSI", "unstable", 0, "chaotic"),
        Band(2500 * RPM, 4000 * RPM, "SSI", "stable", 17, "period-17, impacts"),
        Band(4000 * RPM, 4500 * RPM, "DSI", "unstable", 0, "rattle"),
    ), generated_by="test")


def test_lookup_and_band_labels():
    m = demo_map()
    assert m.lookup(1500 * RPM).regime == "NI"
    assert m.lookup(-2200 * RPM).verdict == "unstable"          # reverse rotation: |speed|
    assert m.lookup(900 * RPM) is None and m.lookup(5000 * RPM) is None
    assert m.bands[1].label() == "2000-2500 rpm"


def test_heading_into_unstable_band_times_the_linear_extrapolation():
    m = demo_map()
    s, rate = 1800 * RPM, 50 * RPM                                 # 50 rpm/s: 200 rpm to go = 4 s
    hit = m.heading_into_unstable(s, rate, lookahead_s=5.0)
    assert hit.band is m.bands[1] and hit.time_s == pytest.approx(4.0)
    assert hit.message() == "heading into unstable band 2000-2500 rpm in 4.0 s"
    assert m.heading_into_unstable(s, rate, lookahead_s=3.9) is None
    assert m.heading_into_unstable(s, -rate, lookahead_s=100.0) is None     # running down, away from it
    assert m.heading_into_unstable(s, 0.0, lookahead_s=100.0) is None
    inside = m.heading_into_unstable(2100 * RPM, 0.0, 5.0)
    assert inside.time_s == 0.0 and inside.message().startswith("in unstable band 2000-2500 rpm")
    # running down from 4800 rpm: the DSI band's upper edge, 300 rpm at 100 rpm/s
    down = m.heading_into_unstable(4800 * RPM, -100 * RPM, 10.0)
    assert down.band is m.bands[3] and down.time_s == pytest.approx(3.0)
    # a fast run-up passes the first unstable band first
    assert m.heading_into_unstable(1500 * RPM, 2000 * RPM, 10.0).band is m.bands[1]


def test_bands_from_points_merge_neighbours_with_equal_classes():
    pts = [(100.0, "NI", "stable", 1, "a"), (110.0, "NI", "stable", 1, "b"), (120.0, "SSI", "unstable", 0, "c"),
           (130.0, "NI", "stable", 1, "d")]
    bands = bands_from_points(pts[::-1])
    assert [(b.low, b.high, b.regime) for b in bands] == [(100.0, 115.0, "NI"), (115.0, 125.0, "SSI"),
                                                          (125.0, 130.0, "NI")]
    assert bands[0].note == "a"


def test_write_read_round_trip(tmp_path):
    m = demo_map()
    path = write_stability_map(tmp_path / "m.yaml", m)
    back = read_stability_map(path)
    assert back.model == m.model and back.mesh == m.mesh and back.generated_by == "test"
    for a, b in zip(back.bands, m.bands, strict=True):
        assert (a.regime, a.verdict, a.period, a.note) == (b.regime, b.verdict, b.period, b.note)
        assert a.low == pytest.approx(b.low, abs=1e-6) and a.high == pytest.approx(b.high, abs=1e-6)
    assert "low_rpm: 2000.0" in path.read_text()


@pytest.mark.parametrize("edit, key", [
    ("regime: NI", "regime"), ("verdict: stable", "verdict"), ("low: 104.7", "low"), ("period: 1", "period"),
])
def test_bad_map_files_name_the_key(tmp_path, edit, key):
    good = ("stability_map:\n  model: m\n  mesh: first\n  bands:\n"
            "  - {low: 104.7, high: 209.4, regime: NI, verdict: stable, period: 1}\n")
    field, value = edit.split(": ")
    bad_value = {"regime": "XYZ", "verdict": "maybe", "low": "-1", "period": "1.5"}[key]
    path = tmp_path / "bad.yaml"
    path.write_text(good.replace(edit, f"{field}: {bad_value}"))
    with pytest.raises(ConfigError, match=rf"bad.yaml: stability_map.bands\[0\].{key} = "):
        read_stability_map(path)


def test_overlapping_bands_are_refused(tmp_path):
    path = tmp_path / "o.yaml"
    path.write_text("stability_map:\n  model: m\n  mesh: x\n  bands:\n"
                    "  - {low: 1, high: 3, regime: NI, verdict: stable, period: 1}\n"
                    "  - {low: 2, high: 4, regime: NI, verdict: stable, period: 1}\n")
    with pytest.raises(ConfigError, match="sorted and not overlapping"):
        read_stability_map(path)


def test_the_default_map_was_written_by_its_command_and_has_an_unstable_band():
    m = read_stability_map(resolve_map_path("amt_two_speed"))
    assert (m.model, m.mesh) == ("amt_two_speed", "first")
    assert m.generated_by.startswith("gear-dynamics stability-map amt_two_speed ")
    assert m.bands[0].low == pytest.approx(1000 * RPM) and m.bands[-1].high == pytest.approx(12000 * RPM)
    assert any(b.unstable for b in m.bands)
    assert all(a.high == b.low for a, b in zip(m.bands, m.bands[1:], strict=False))


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "gear_dynamics.cli", *args], capture_output=True, text=True,
                          timeout=300)


def test_cli_writes_a_map_that_classifies_like_analyze_window(tmp_path):
    """Three speeds of amt_two_speed: the bands carry the verdicts analyze_window gives at those speeds
    (the default map's 2700 rpm point is chaotic, 6000 rpm is period-17 without impact). The window
    is 1.2 s: the chaos verdict needs converged indicators, and at 2700 rpm 0.3 s (229 mesh cycles:
    K 0.92 from the newest half, 0.77 from all) and 0.6 s give "unknown (too short)"."""
    out = tmp_path / "amt.yaml"
    r = run_cli("stability-map", "amt_two_speed", "--speeds-rpm", "2700:6000:2", "--mesh", "first",
                "--output", str(out), "--discard", "0.2", "--window", "1.2", "--quiet")
    assert r.returncode == 0, r.stderr
    m = read_stability_map(out)
    assert [(b.regime, b.verdict, b.period) for b in m.bands] == [("SSI", "unstable", 0), ("NI", "stable", 17)]
    assert m.bands[0].low == pytest.approx(2700 * RPM) and m.bands[0].high == pytest.approx(4350 * RPM)
    assert "--discard 0.2 --window 1.2" in m.generated_by
    assert "2700-4350 rpm" in r.stdout


@pytest.mark.parametrize("args, message", [
    (["--speeds-rpm", "1000:2000", "--mesh", "first"], "--speeds-rpm: A:B:N = '1000:2000'"),
    (["--speeds-rpm", "2000:1000:3", "--mesh", "first"], "0 < A < B"),
    (["--speeds-rpm", "1000:2000:3", "--mesh", "third"], "--mesh = 'third': expected one of first, second"),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, args, message):
    r = run_cli("stability-map", "amt_two_speed", *args, "--output", str(tmp_path / "x.yaml"))
    assert r.returncode == 2
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1
