"""The distance agent (rules 4, 5): the wall looked at, measured.

It takes the vertical plane in sight whose normal faces the direction the
wall symbol expects (within 20 degrees), and writes the plane (normal n into
the room, offset d: n.p + d = 0) and the wall's distance from the odometry
origin on the symbol.  modelLastWall also writes the room's size and centre
from the four walls.
"""

from __future__ import annotations

import logging
import math

from .body import fmt, num
from .paper import PaperAgent

log = logging.getLogger("agm.agents.distance")
TOLERANCE = math.radians(20)


def facing_wall(walls: list, direction: float):
    """The plane whose normal points back along ``direction`` (towards the robot)."""
    best = None
    for w in walls:
        a = math.atan2(-w.normal[1], -w.normal[0])
        off = abs(math.atan2(math.sin(a - direction), math.cos(a - direction)))
        if off <= TOLERANCE and (best is None or w.points > best.points):
            best = w
    return best


def wall_attributes(w) -> dict[str, str]:
    n = math.hypot(w.normal[0], w.normal[1])
    nx, ny, d = w.normal[0] / n, w.normal[1] / n, w.d / n
    return {"nx": fmt(nx), "ny": fmt(ny), "d": fmt(d), "distance": fmt(abs(d))}


class DistanceAgent(PaperAgent):
    RULES = ("modelWall", "modelLastWall")

    def _measure(self, model, wall_id: int) -> dict[str, str] | None:
        sym = model.symbols[wall_id]
        direction = num(sym, "direction")
        heading = self.body.state()["odometry"][2]
        for pitch in (0.0, math.radians(15)):        # over the furniture if it hides the wall
            scan = self.body.look(direction - heading, pitch)
            w = facing_wall(scan.percept.walls, direction)
            if w is not None:
                attrs = wall_attributes(w)
                log.info("distance: wall %d at %s m", wall_id, attrs["distance"])
                return attrs
        log.warning("distance: no wall facing %.0f deg in sight", math.degrees(direction))
        return None

    def on_modelWall(self, model, step):
        wid = int(step.params["w1"])
        attrs = self._measure(model, wid)
        if attrs is None:
            return None
        new = self.apply(model, step)
        new.symbols[wid].attributes.update(attrs)
        return new

    def on_modelLastWall(self, model, step):
        wid, fid = int(step.params["w4"]), int(step.params["f"])
        attrs = self._measure(model, wid)
        if attrs is None:
            return None
        new = self.apply(model, step)
        new.symbols[wid].attributes.update(attrs)
        new.symbols[fid].attributes.update(room_extent(new, fid))
        return new


def room_extent(model, floor_id: int) -> dict[str, str]:
    """Size and centre of the room from its four modelled walls: opposite walls
    (antiparallel normals) bound one axis each."""
    walls = [model.symbols[l.dst] for l in model.links_of(floor_id) if l.src == floor_id and l.label == "wall"]
    planes = [(num(w, "nx"), num(w, "ny"), num(w, "d")) for w in walls if "nx" in w.attributes]
    if len(planes) != 4:
        return {}
    yaw = float(model.symbols[floor_id].attributes.get("yaw", 0.0))
    ax = (math.cos(yaw), math.sin(yaw))
    along = sorted(planes, key=lambda p: abs(p[0] * ax[0] + p[1] * ax[1]), reverse=True)
    out = {}
    centre = [0.0, 0.0]
    for name, pair in (("width", along[:2]), ("depth", along[2:])):
        (n1x, n1y, d1), (n2x, n2y, d2) = pair
        if n1x * n2x + n1y * n2y > -0.9:
            return {}                                  # not opposite walls: leave the room unsized
        # n1.p = -d1 on one wall, n1.p = d2 on the other (n2 = -n1): the room lies between.
        out[name] = fmt(d1 + d2)
        mid = (d2 - d1) / 2
        centre[0] += n1x * mid
        centre[1] += n1y * mid
    out["cx"], out["cy"] = fmt(centre[0]), fmt(centre[1])
    return out
