"""The rates figure reads without the README: labelled axes, a titled legend, a note on
what bars and whiskers are, and bars at 0 that are drawn and labelled."""

from __future__ import annotations

import pytest

from controllers.evaluation.plots import RATES_NOTE, rates_plot, short_label

pytest.importorskip("matplotlib")


def _record(scenario, policy, index, success, collisions):
    return {
        "scenario": scenario,
        "policy": policy,
        "index": index,
        "status": "ok",
        "episode": {"success": success, "collisions": collisions},
    }


def test_rates_plot_labels_zero_bars_and_empty_groups():
    records = [_record("paper", "gotogoal", i, False, 0) for i in range(3)]
    records += [_record("paper", "cbf:gamma=2.0", i, True, 0) for i in range(3)]
    fig = rates_plot(records, ["paper", "crossing"], ["gotogoal", "cbf:gamma=2.0"])
    success, collision = fig.axes
    for ax in (success, collision):
        assert ax.get_ylabel() == "fraction of episodes"
        assert ax.get_ylim()[0] < 0  # a mark at 0 is above the lower spine
    assert collision.get_xlabel() == "scenario"
    texts = [t.get_text() for t in success.texts]
    assert texts.count("0.00\nn=3") == 1 and "1.00\nn=3" in texts  # the value on every bar
    assert texts.count("no\nepisodes") == 2  # crossing has none
    assert [t.get_text() for t in collision.texts].count("0.00\nn=3") == 2
    zero_marks = [c for c in success.collections if c.get_linewidth()[0] == 3]
    assert len(zero_marks) == 1  # gotogoal's success on paper: 0, drawn
    legend = fig.legends[0]
    assert legend.get_title().get_text() == "policy"
    assert [t.get_text() for t in legend.get_texts()] == ["gotogoal", "cbf:gamma=2.0"]
    assert all(h.get_facecolor()[3] > 0 for h in legend.legend_handles)  # filled, not outlines
    assert RATES_NOTE in [t.get_text() for t in fig.texts]


def test_short_labels():
    assert short_label("cbf:gamma=2.0") == "cbf:gamma=2.0"
    assert short_label("package.module:Factory") == "Factory"
    assert short_label("package.module:Factory:k=1") == "Factory:k=1"
    assert short_label("dir/file.py:Factory") == "Factory"
    assert short_label("offline") == "offline"
