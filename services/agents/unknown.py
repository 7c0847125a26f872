"""The unknown agent (rules 6, 8, 9, 10, and the refutations): obstacles,
tables, objects on tables, mugs.

detectObstacle: it looks around for something standing free on the floor
that could be a table (0.55-1.15 m high, 0.15-0.8 m across, away from the
walls) and not yet modelled, and proposes the nearest, with its bounding
cylinder.  modelTable: close to it, a round horizontal top at table height
over it makes it a table (centre, radius, height); anything else, it
proposes modelNotTable.  detectObjectInTable: something on the table's top
not yet modelled, cylinders first; nothing, it proposes modelTableWithoutMug.
modelMugInTable: the object is a mug-sized cylinder (its ends and radius
written on it); otherwise modelNotMug.  The refutations are the grammar's
passive rules: the executive verifies them and the next plan goes on.
"""

from __future__ import annotations

import logging
import math

from .body import fmt, num, symbols_of
from .paper import PaperAgent

log = logging.getLogger("agm.agents.unknown")

TABLE_HEIGHT = (0.55, 1.15)
TABLE_SIZE = (0.15, 0.8)
MUG_RADIUS = (0.025, 0.07)
MUG_HEIGHT = (0.05, 0.16)
TOP_BONUS = 2.0
MODELLED = ("obstacle", "table", "notTable", "exploredTable")


def _xy(p) -> tuple[float, float]:
    return float(p[0]), float(p[1])


def merge_obstacles(scans: list) -> list:
    """One entry per thing seen from several views (the one seen with most points)."""
    out: list = []
    for o in sorted((o for s in scans for o in s.percept.obstacles), key=lambda o: -o.points):
        if all(math.dist(_xy(o.center), _xy(k.center)) > max(0.3, k.radius) for k in out):
            out.append(o)
    return out


def wall_clearance(model, x: float, y: float) -> float:
    planes = [(num(w, "nx"), num(w, "ny"), num(w, "d")) for w in symbols_of(model, "wall") if "nx" in w.attributes]
    return min((nx * x + ny * y + d for nx, ny, d in planes), default=math.inf)


def could_be_table(model, o) -> bool:
    x, y = _xy(o.center)
    return (TABLE_HEIGHT[0] <= o.zmax <= TABLE_HEIGHT[1] and TABLE_SIZE[0] <= o.radius <= TABLE_SIZE[1]
            and wall_clearance(model, x, y) - o.radius > 0.2)


def known(model, x: float, y: float, types, reach: float) -> bool:
    return any(math.dist((x, y), (num(s, "x"), num(s, "y"))) < reach
               for s in symbols_of(model, *types) if "x" in s.attributes)


def object_attributes(ob) -> dict[str, str]:
    if ob.kind == "cylinder":
        (x0, y0, z0), (x1, y1, z1) = ob.bottom, ob.top
        return {"shape": "cylinder", "x": fmt((x0 + x1) / 2), "y": fmt((y0 + y1) / 2), "z": fmt((z0 + z1) / 2),
                "x0": fmt(x0), "y0": fmt(y0), "z0": fmt(z0), "x1": fmt(x1), "y1": fmt(y1), "z1": fmt(z1),
                "radius": fmt(ob.radius)}
    x, y, z = ob.center
    return {"shape": ob.kind, "x": fmt(x), "y": fmt(y), "z": fmt(z), "radius": fmt(ob.radius)}


class UnknownAgent(PaperAgent):
    RULES = ("detectObstacle", "modelTable", "detectObjectInTable", "modelMugInTable",
             "modelNotTable", "modelNotMug", "modelTableWithoutMug")
    SETTINGS = ("prefer_tops",)
    prefer_tops = True     # settings key: rank obstacles with a table top in sight as if 2 m nearer

    def cost(self, here, o) -> float:
        d = math.dist(here, _xy(o.center))
        return d - TOP_BONUS if self.prefer_tops and o.table >= 0 else d

    def on_detectObstacle(self, model, step):
        bx, by, _ = self.body.state()["odometry"]
        seen = merge_obstacles(self.body.look_around())
        new_ones = [o for o in seen if could_be_table(model, o)
                    and not known(model, *_xy(o.center), MODELLED, max(0.5, o.radius))]
        log.info("unknown: %d things seen, %d could be new tables", len(seen), len(new_ones))
        if not new_ones:
            return None
        o = min(new_ones, key=lambda o: self.cost((bx, by), o))
        new = self.apply(model, step)
        x, y = _xy(o.center)
        new.symbols[int(step.params["o"])].attributes.update(
            {"x": fmt(x), "y": fmt(y), "radius": fmt(o.radius), "height": fmt(o.zmax)})
        return new

    def on_modelTable(self, model, step):
        o = model.symbols[int(step.params["o"])]
        ox, oy = num(o, "x"), num(o, "y")
        self.body.gaze(ox, oy, num(o, "height"))
        tops = [t for t in self.body.look().percept.tables
                if math.dist(_xy(t.center), (ox, oy)) < max(0.35, num(o, "radius"))]
        if not tops:
            log.info("unknown: obstacle %d has no table top: not a table", o.id)
            return self.apply(model, step, "modelNotTable", {"r": step.params["r"], "o": step.params["o"]})
        t = max(tops, key=lambda t: t.points)
        new = self.apply(model, step)
        x, y = _xy(t.center)
        new.symbols[o.id].attributes.update({"x": fmt(x), "y": fmt(y), "radius": fmt(t.radius),
                                             "height": fmt(t.z)})
        return new

    def _on_table(self, model, t):
        tx, ty, r = num(t, "x"), num(t, "y"), num(t, "radius")
        self.body.gaze(tx, ty, num(t, "height"))
        return [ob for ob in self.body.look().percept.objects if math.dist(_xy(ob.center), (tx, ty)) < r]

    def on_detectObjectInTable(self, model, step):
        t = model.symbols[int(step.params["t"])]
        objects = [ob for ob in self._on_table(model, t)
                   if not known(model, *_xy(ob.center), ("object", "mug", "notMug"), 0.1)]
        if not objects:
            log.info("unknown: nothing new on table %d: no mug there", t.id)
            return self.apply(model, step, "modelTableWithoutMug", {"r": step.params["r"], "t": step.params["t"]})
        ob = min(objects, key=lambda ob: ob.kind != "cylinder")
        new = self.apply(model, step)
        new.symbols[int(step.params["o"])].attributes.update(object_attributes(ob))
        return new

    def on_modelMugInTable(self, model, step):
        t, o = model.symbols[int(step.params["t"])], model.symbols[int(step.params["o"])]
        here = [ob for ob in self._on_table(model, t)
                if math.dist(_xy(ob.center), (num(o, "x"), num(o, "y"))) < 0.1]
        mug = next((ob for ob in here if ob.kind == "cylinder"
                    and MUG_RADIUS[0] <= ob.radius <= MUG_RADIUS[1]
                    and MUG_HEIGHT[0] <= abs(ob.top[2] - ob.bottom[2]) <= MUG_HEIGHT[1]), None)
        if mug is None:
            log.info("unknown: object %d is not a mug", o.id)
            return self.apply(model, step, "modelNotMug", dict(step.params))
        new = self.apply(model, step)
        new.symbols[o.id].attributes.update(object_attributes(mug))
        return new
