"""``zonoenv demo``'s timeline: the detection times and DET spells it prints."""

from __future__ import annotations

from controllers.coordination.messages import EventLog
from controllers.paper_demo import timeline


def test_timeline_names_each_detection_and_each_spell_of_det():
    log = EventLog()
    modes = ["REG", "DET", "DET", "REG", "STOP", "DET"]
    for k, mode in enumerate(modes):
        log.times.append(0.3 * k)
        log.modes.append({"robot_0": "REG", "robot_1": mode})
    log.event(0.3, "robot_1", "detect", "robot_0")
    log.event(1.5, "robot_1", "detect", None)
    log.event(0.3, "robot_1", "resolve", "robot_0")  # not a detection
    found, det = timeline(log)
    assert found == "  detections [s]: robot_1 at 0.3 (robot_0), 1.5"
    assert det == "  DET mode [s]: robot_1 0.3-0.6, 1.5-1.5"  # robot_0 never in DET


def test_timeline_of_a_run_without_conflicts():
    log = EventLog()
    log.times.append(0.0)
    log.modes.append({"robot_0": "REG"})
    assert timeline(log) == ["  detections [s]: none", "  DET mode [s]: none"]
