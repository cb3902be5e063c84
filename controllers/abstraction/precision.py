"""The precision conditions that the offline and online guarantees rely on.

eps >= v_max tau / 2 makes inter-sample safety follow from the sampled one (a
point of the step's arc is within v tau / 2 of an end point, whose cell keeps
radius + eps from every obstacle), and eps >= radius + eta / 2 + sagitta makes
the eps-boxes of the online collision check contain the robot's swept disk.
"""

from __future__ import annotations

from zonoenv.dynamics import arc_sagitta
from zonoenv.scenario import AbstractionParams, RobotSpec


def check_precision(params: AbstractionParams, robot: RobotSpec, tau: float) -> list[str]:
    """The precision conditions the offline and online guarantees rely on; problems found.

    Returns:
        Human-readable violations (empty when eps is large enough).
    """
    v_max = max(abs(robot.v_range[0]), abs(robot.v_range[1]))
    w_max = max(abs(robot.omega_range[0]), abs(robot.omega_range[1]))
    eta = max(params.state_eta[0], params.state_eta[1])
    out = []
    if params.eps < v_max * tau / 2:
        out.append(
            f"eps {params.eps} < v_max tau / 2 = {v_max * tau / 2:.3g} (inter-sample safety)"
        )
    need = robot.radius + eta / 2 + float(arc_sagitta(v_max, w_max, tau))
    if params.eps < need:
        out.append(f"eps {params.eps} < radius + eta/2 + sagitta = {need:.3g} (online cells)")
    return out


__all__ = ["check_precision"]
