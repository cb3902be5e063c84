"""The precision conditions on eps, against their closed forms."""

from __future__ import annotations

import pytest

from controllers.abstraction.precision import check_precision
from zonoenv.scenario import AbstractionParams, Region, RobotSpec

# radius 0.1 m, v in [0, 1] m/s, omega in [-1.5, 1.5] rad/s; eta 0.05 m
ROBOT = RobotSpec(start=(1.0, 1.0, 0.0), goal=Region.box(2, 3, 2, 3))


def _need(tau: float) -> tuple[float, float]:
    """(v_max tau / 2, radius + eta / 2 + |v omega| tau^2 / 8)."""
    return 1.0 * tau / 2, 0.1 + 0.05 / 2 + 1.0 * 1.5 * tau * tau / 8


@pytest.mark.parametrize(
    ("eps", "tau", "broken"),
    [
        (0.2, 0.3, []),
        (0.145, 0.3, ["inter-sample"]),  # 0.1419 <= 0.145 < 0.15
        (0.12, 0.2, ["online cells"]),  # 0.1 <= 0.12 < 0.1325
        (0.05, 0.3, ["inter-sample", "online cells"]),
    ],
)
def test_each_condition_is_reported_exactly_when_it_fails(eps, tau, broken):
    sample, cells = _need(tau)
    assert (eps < sample) == ("inter-sample" in broken)
    assert (eps < cells) == ("online cells" in broken)
    found = check_precision(AbstractionParams(eps=eps), ROBOT, tau)
    assert len(found) == len(broken)
    for text, word in zip(found, broken, strict=True):
        assert word in text and f"eps {eps}" in text
