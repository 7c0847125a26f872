"""The saccade agent (rules 2, 3, 7): gaze and platform motion.

lookFirstWall: the four walls a rectangular room has are expected at the
room's yaw plus multiples of 90 degrees; it writes that direction on each new
wall symbol and turns the head to the first.  lookNextWall: the head turns to
the next wall's direction.  approachObstacle: the base drives to a point that
keeps the obstacle's bounding circle 0.75 m off, facing it, and the head
looks at its top, where a table top would be.
"""

from __future__ import annotations

import math

from .body import fmt, num, wrap
from .paper import PaperAgent

STAND_OFF = 0.75     # metres between the robot and the obstacle's bounding circle


class SaccadeAgent(PaperAgent):
    RULES = ("lookFirstWall", "lookNextWall", "approachObstacle")

    def _look_towards(self, direction: float) -> dict:
        byaw = self.body.state()["odometry"][2]
        return self.body.command(head=(wrap(direction - byaw), 0.0))

    def on_lookFirstWall(self, model, step):
        yaw = num(model.symbols[int(step.params["f"])], "yaw")
        new = self.apply(model, step)
        for k, var in enumerate(("w1", "w2", "w3", "w4")):
            new.symbols[int(step.params[var])].attributes["direction"] = fmt(wrap(yaw + k * math.pi / 2))
        self.report_pose(model, self._look_towards(yaw))
        return new

    def on_lookNextWall(self, model, step):
        direction = num(model.symbols[int(step.params["w2"])], "direction")
        self.report_pose(model, self._look_towards(direction))
        return self.apply(model, step)

    def on_approachObstacle(self, model, step):
        o = model.symbols[int(step.params["o"])]
        ox, oy, r, h = (num(o, k) for k in ("x", "y", "radius", "height"))
        bx, by, _ = self.body.state()["odometry"]
        d = math.hypot(ox - bx, oy - by)
        reach = r + STAND_OFF
        if d > reach:   # stop short of it on the line towards it
            tx, ty = ox + (bx - ox) * reach / d, oy + (by - oy) * reach / d
        else:
            tx, ty = bx, by
        self.body.goto(tx, ty, face=(ox, oy))
        self.body.gaze(ox, oy, h)
        self.report_pose(model, self.body.state())
        return self.apply(model, step)
