"""The yaw agent (rule 1, modelYaw): the robot's orientation in the room.

It looks around and takes the room's yaw from the walls it sees: every wall's
normal, modulo 90 degrees (a rectangular room), averaged on the circle and
weighted by how many points the wall has.  The yaw is written on the floor
symbol: the angle of the room's first axis in the odometry frame.
"""

from __future__ import annotations

import logging
import math

from .body import fmt
from .paper import PaperAgent

log = logging.getLogger("agm.agents.yaw")


def room_yaw(walls: list) -> float | None:
    """The room's axis angle in (-pi/4, pi/4] from wall normals (4-fold symmetric mean)."""
    s = c = 0.0
    for w in walls:
        a = math.atan2(w.normal[1], w.normal[0])
        s += w.points * math.sin(4 * a)
        c += w.points * math.cos(4 * a)
    if s == c == 0.0:
        return None
    return math.atan2(s, c) / 4


class YawAgent(PaperAgent):
    RULES = ("modelYaw",)

    def on_modelYaw(self, model, step):
        scans = self.body.look_around()
        walls = [w for scan in scans for w in scan.percept.walls]
        yaw = room_yaw(walls)
        if yaw is None:
            log.warning("yaw: no wall in sight")
            return None
        log.info("yaw: room axis at %.2f deg from %d wall sightings", math.degrees(yaw), len(walls))
        new = self.apply(model, step)
        new.symbols[int(step.params["f"])].attributes["yaw"] = fmt(yaw)
        self.report_pose(model, {"odometry": scans[-1].odometry, "head": scans[-1].head})  # where it looked last
        return new
