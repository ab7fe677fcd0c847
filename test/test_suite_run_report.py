"""The run report reads a bag alone: a synthetic bag with known analyses, commands and diagnostics
gives the numbers it was built with."""
import json
import math

import pytest
from rclpy.serialization import serialize_message

from gear_dynamics.io.bag import BagWriter
from gear_dynamics.suite.run_report import collect, write_run_report

T0 = 1_800_000_000 * 10**9


def _stamp(msg, t):
    ns = T0 + round(t * 1e9)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    return ns


def _bag(path):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from gear_dynamics_msgs.msg import DampingCommand, MeshAnalysis, MeshStateBlock
    with BagWriter(path) as bag:
        for topic, typ in (("/gear/analysis", "MeshAnalysis"), ("/gear/damping_cmd", "DampingCommand"),
                           ("/gear/state", "MeshStateBlock")):
            bag.add_topic(topic, f"gear_dynamics_msgs/msg/{typ}")
        bag.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
        # the state stream: 3 blocks of 4 samples, the third after a gap
        for first in (0, 4, 12):
            st = MeshStateBlock(sample_period=0.01, first_sample_index=first, mesh_name="first", dte=[0.0] * 4)
            ns = _stamp(st, first * 0.01)
            bag.write("/gear/state", serialize_message(st), ns)
        # commands: disabled for t < 10 s, enabled 10-14 s, disabled after
        for j in range(40):
            t = 0.5 * j
            cmd = DampingCommand(sample_period=0.01, mesh_name="first", enabled=10.0 <= t < 14.0,
                                 command=[0.0] * 50)
            ns = _stamp(cmd, t)
            bag.write("/gear/damping_cmd", serialize_message(cmd), ns)
        # analyses of 0.5 s windows every 0.5 s: a run-up to 3000 rpm over 8 s, then a hold
        for j in range(38):
            t = 0.5 * j
            rpm = min(3000.0, 3000.0 * t / 8.0)
            a = MeshAnalysis(window_duration=0.5, mesh_name="first", pinion_speed_mean=rpm * 2 * math.pi / 60,
                             dte_rms=2.0e-6 if (10.0 <= t < 13.5) else 4.0e-6,
                             contact_regime=MeshAnalysis.REGIME_SINGLE_SIDED if rpm < 1000
                             else MeshAnalysis.REGIME_NO_IMPACT,
                             verdict=MeshAnalysis.VERDICT_STABLE)
            ns = _stamp(a, t)
            bag.write("/gear/analysis", serialize_message(a), ns)
        for j, rtf in enumerate((3.0, 4.0, 5.0)):
            arr = DiagnosticArray(status=[DiagnosticStatus(name="gear_model: model", values=[
                KeyValue(key="realtime_factor", value=str(rtf)), KeyValue(key="deadline_misses", value=str(j)),
                KeyValue(key="blocks", value=str(100 * (j + 1))), KeyValue(key="divergences", value="0"),
                KeyValue(key="rejected_inputs", value="1")])])
            bag.write("/diagnostics", serialize_message(arr), T0 + j * 10**9)
    return path


def test_run_report_numbers_come_from_the_bag(tmp_path):
    bag = _bag(tmp_path / "bag")
    s, windows = collect(bag)
    assert (s.realtime_factor_median, s.realtime_factor_min) == (4.0, 3.0)
    assert (s.deadline_misses, s.blocks, s.rejected_inputs) == (2, 300, 1)
    assert s.state_samples == 12 and s.state_gaps == 1
    assert len(windows) == 38
    # windows inside [10, 14) are controlled: starts 10.0 .. 13.0 (a window starting at 13.5 ends at 14.0)
    assert [w.t for w in windows if w.controlled] == pytest.approx([10.0, 10.5, 11.0, 11.5, 12.0, 12.5, 13.0, 13.5])
    (effect,) = s.control_effect
    assert effect["speed_rpm"] == pytest.approx(3000.0)
    assert effect["windows_on"] == 8 and effect["windows_off"] == 38 - 16 - 8
    assert effect["dte_rms_on_m"] == pytest.approx(2.0e-6 * 7 / 8 + 4.0e-6 / 8)
    assert effect["dte_rms_off_m"] == pytest.approx(4.0e-6)
    bands = {(r["rpm_low"], tuple(sorted(r["regimes"]))) for r in s.regimes_by_speed}
    assert (0.0, ("single-sided impacts (SSI)",)) in bands and (3000.0, ("no impact (NI)",)) in bands


def test_run_report_writes_markdown_json_and_the_figure(tmp_path):
    bag = _bag(tmp_path / "bag")
    text = write_run_report(bag, tmp_path / "report")
    assert "real-time factor median 4" in text and "controller on first at 3000 rpm" in text
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    assert summary["control_windows"] == 8
    png = (tmp_path / "report" / "dte_rms_over_speed.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert "dte_rms_over_speed.png" in (tmp_path / "report" / "report.md").read_text()


def _condition_bag(path, error_tooth=5):
    """A fault-demo-like bag: the rig's measured stream starts at profile time 2 s, the injected fault
    (tooth 5, growing 0.05 /s to 0.1) from profile time 14 s, condition windows of 0.5 s (5 revolutions
    at 20 pi rad/s) OK before 12.5 s of the bag, WARN once, then ERROR from the window 12.5-13.0 s."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from gear_dynamics_msgs.msg import GearCondition, MeshStateBlock
    with BagWriter(path) as bag:
        bag.add_topic("/gear/state", "gear_dynamics_msgs/msg/MeshStateBlock")
        bag.add_topic("/rig/measured", "gear_dynamics_msgs/msg/MeshStateBlock")
        bag.add_topic("/gear/condition", "gear_dynamics_msgs/msg/GearCondition")
        bag.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
        for topic in ("/gear/state", "/rig/measured"):
            st = MeshStateBlock(sample_period=0.001, first_sample_index=2000, mesh_name="first", dte=[0.0] * 4)
            ns = _stamp(st, 0.0)
            bag.write(topic, serialize_message(st), ns)
        for j in range(30):
            t = 0.5 * j
            level = GearCondition.LEVEL_ERROR if t >= 12.5 else GearCondition.LEVEL_WARN if t == 12.0 \
                else GearCondition.LEVEL_OK
            score = 40.0 if level == GearCondition.LEVEL_ERROR else 7.0 if level == GearCondition.LEVEL_WARN else 1.0
            c = GearCondition(mesh_name="first", gear="pinion", teeth=17, revolutions=5, window_duration=0.5,
                              speed=20 * math.pi, baseline_ready=j >= 10, level=level,
                              worst_indicator="model_residual_rms", suspected_tooth=error_tooth if level else 0,
                              indicator_names=["na4", "residual_rms", "crest_factor", "model_residual_rms"],
                              indicator_values=[3.0, 1e-7, 3.0, 1e-7], indicator_scores=[1.0, 1.0, 1.0, score])
            ns = _stamp(c, t)
            bag.write("/gear/condition", serialize_message(c), ns)
        st = DiagnosticStatus(name="rig_simulator: rig simulator", values=[
            KeyValue(key=k, value=str(v)) for k, v in (("fault", "first/gear1 tooth 5"), ("fault_start_s", 14.0),
                                                       ("fault_loss", 0.1), ("fault_growth_per_s", 0.05))])
        bag.write("/diagnostics", serialize_message(DiagnosticArray(status=[st])), T0 + 10**9)
    return path


def test_run_report_condition_section_delay_size_and_figure(tmp_path):
    text = write_run_report(_condition_bag(tmp_path / "bag"), tmp_path / "report")
    # onset at bag time 14 - 2 = 12 s; the first ERROR window ends at 13.0 s: 1 s = 10 revolutions
    assert "condition: 30 windows of 5 revolutions, 10 learning the baseline, 5 at ERROR" in text
    assert "first WARN: t = 12.500 s" in text and "first ERROR: t = 13.000 s" in text
    assert "(stream time 12.000 s)" in text
    assert "10.0 revolutions after the onset, severity then 0.05, suspected tooth 5 (right" in text
    assert ("model-based residual in 30 of 30 windows; first ERROR by it: window ending 13.000 s, 10.0 "
            "revolutions after the onset, severity then 0.05, suspected tooth 5") in text
    png = (tmp_path / "report" / "condition_over_time.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert "condition_over_time.png" in (tmp_path / "report" / "report.md").read_text()
    wrong = write_run_report(_condition_bag(tmp_path / "bag2", error_tooth=11), tmp_path / "report2")
    assert "suspected tooth 11 (WRONG, the fault is on 5)" in wrong


def test_run_report_without_condition_windows_has_no_condition_section(tmp_path):
    text = write_run_report(_bag(tmp_path / "bag"), tmp_path / "report")
    assert "condition:" not in text and not (tmp_path / "report" / "condition_over_time.png").exists()
