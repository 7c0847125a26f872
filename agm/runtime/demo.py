"""``agm demo``: the paper's experiment (section 7), once, from the initial model.

It starts the stack of a settings file (default configs/mug-sim.toml: the
SAPIEN room, perception, the four agents) on a free port with a fresh state
directory, waits until every component is alive (the sim's first frame takes
seconds), gives the executive the mission, and follows the events until the
mission is achieved.  Then it checks the model against the room as built:
four walls, a table holding a mug, and the modelled geometry (mug centre,
table radius, wall distances) against ground truth.

The report is the paper's Table 11 (source, event, model version, time) and
a summary; ``--json`` prints ``{"success", "mission_seconds", "plan",
"events", "errors": {...}, ...}`` for scripts.
"""

from __future__ import annotations

import math
import socket
import tempfile
import threading
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..protocol import decode_event, decode_mission_reply, encode_mission
from .settings import PATH_KEYS, load_settings

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_CONFIG = ROOT / "configs" / "mug-sim.toml"
IDLE_MISSION = "# Nothing to do until the demo gives the real mission.\n{\n\tr:robot(0,0)\n}\n"
TOLERANCES_CM = {"mug_centre_cm": 3.0, "table_radius_cm": 2.0, "wall_distance_cm": 5.0}


class DemoError(RuntimeError):
    pass


@dataclass
class Options:
    config: Path = DEFAULT_CONFIG
    seed: int = 0
    mug_on: str | None = None
    nearest: str | None = None
    speed: float | None = None
    timeout: float = 180.0
    log: Path | None = None
    out: object = None             # stream for the components' log lines (None: the log file only)
    overrides: list[str] = field(default_factory=list)   # "component.key=value" (a TOML value)
    workdir: Path | None = None    # settings, state and log of the run (default: a new temporary dir)


@dataclass
class Run:
    settings_path: Path
    log_path: Path
    events: list[dict] = field(default_factory=list)
    t0: float = 0.0
    achieved_at: float | None = None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def derive_settings(opt: Options, work: Path) -> Path:
    """The config with a free port, a fresh state dir, the seed, an idle mission."""
    cfg_path = Path(opt.config).resolve()
    cfg = tomllib.loads(cfg_path.read_text(encoding="utf-8"))
    cfg["state_dir"] = str(work / "state")
    cfg.setdefault("zenoh", {})["endpoint"] = f"tcp/127.0.0.1:{free_port()}"
    idle = work / "idle.aggt"
    idle.write_text(IDLE_MISSION, encoding="utf-8")
    roles = [c.get("role") for c in cfg.get("component", [])]
    for role in ("executive", "sim", "perception"):
        if role not in roles:
            raise DemoError(f"{cfg_path}: the demo needs a {role} component")
    for c in cfg["component"]:
        for k in PATH_KEYS:
            if k in c:
                c[k] = str((cfg_path.parent / c[k]).resolve())
        if c["role"] == "executive":
            c["real_mission"] = c["mission"]
            c["mission"] = str(idle)
        elif c["role"] == "sim":
            c["seed"] = opt.seed
            for k in ("mug_on", "nearest", "speed"):
                v = getattr(opt, k)
                if v is not None:
                    c[k] = v
        elif c["role"] == "webview":
            c["port"] = free_port()
    by_name = {c["name"]: c for c in cfg["component"]}
    for item in opt.overrides:
        target, sep, value = item.partition("=")
        name, dot, key = target.partition(".")
        if not sep or not dot or name not in by_name:
            raise DemoError(f"--set {item!r}: expected COMPONENT.KEY=VALUE with a component of {cfg_path.name} "
                            f"({', '.join(by_name)})")
        try:
            by_name[name][key] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            by_name[name][key] = value      # a bare word: a string
    import tomli_w
    out = work / "settings.toml"
    out.write_text(tomli_w.dumps(cfg), encoding="utf-8")
    return out


def run(opt: Options) -> dict:
    from .config import component_spec   # zenoh: only when a demo runs, not for `agm --help`
    from .launcher import Launcher
    from .node import Node
    if opt.workdir is not None:
        work = Path(opt.workdir).resolve()
        work.mkdir(parents=True, exist_ok=True)
        if (work / "state").exists():
            raise DemoError(f"{work}/state exists: the demo starts from the initial model, give it a new directory")
    else:
        work = Path(tempfile.mkdtemp(prefix="agm-demo-"))
    settings_path = derive_settings(opt, work)
    settings = load_settings(settings_path)
    log_path = Path(opt.log) if opt.log else work / "demo.log"
    log_file = open(log_path, "w", encoding="utf-8")  # noqa: SIM115 - closed below
    out = _Tee(log_file, opt.out)
    launcher = Launcher(settings, out=out)
    thread = threading.Thread(target=launcher.run, name="launcher", daemon=True)
    exe = next(c for c in settings.components if c["role"] == "executive")
    r = Run(settings_path, log_path)
    import sys
    web = [c for c in settings.components if c["role"] == "webview"]
    print(f"agm demo: seed {opt.seed}, {len(settings.components)} components on {settings.endpoint}"
          + (f"; live view on http://127.0.0.1:{web[0]['port']}/" if web else "")
          + f"; logs in {log_path}", file=sys.stderr, flush=True)
    thread.start()
    try:
        with Node(settings.robot, component_spec(settings.endpoint, "tool"), "tool", "demo", token=False) as node:
            return _follow(node, settings, exe, r, opt)
    finally:
        launcher.stopping.set()
        thread.join(timeout=30)
        log_file.close()


def _follow(node, settings, exe: dict, r: Run, opt: Options) -> dict:
    k = node.keys
    done = threading.Event()

    def on_event(sample):
        e = decode_event(sample.payload.to_bytes()).to_dict()
        r.events.append(e)
        if r.t0 and e["event"] == "mission_achieved" and e["time"] >= r.t0:
            r.achieved_at = e["time"]
            done.set()
    node.subscribe(k.events, on_event)

    wanted = {(c["role"], c["name"]) for c in settings.components if c["role"] != "router"}
    end = time.monotonic() + 120
    while True:
        live = {k.parse_alive(key) for key in node.alive(timeout=1.0)}
        if wanted <= live:
            break
        if time.monotonic() > end:
            missing = ", ".join(sorted(n for _, n in wanted - live))
            raise DemoError(f"components not alive after 120 s: {missing} (see {r.log_path})")
        time.sleep(0.3)

    mission_text = Path(exe["real_mission"]).read_text(encoding="utf-8")
    r.t0 = time.time()
    a = node.get_one(k.mission, encode_mission(mission_text), timeout=10)
    if a is None or not a.ok or not decode_mission_reply(a.payload)["accepted"]:
        raise DemoError(f"the executive did not take the mission: {a.payload[:300] if a else 'no answer'!r}")
    end = time.monotonic() + opt.timeout
    while not done.wait(0.2) and time.monotonic() < end:
        pass        # short waits: Ctrl-C (delivered to any thread) is seen at once

    model = _get(node, k.model, "model")
    truth = _get(node, k.sim_truth, "sim truth")
    return report(r, model, truth)


def _get(node, key: str, what: str):
    from ..protocol import decode_model, unpack
    a = node.get_one(key, timeout=10)
    if a is None or not a.ok:
        raise DemoError(f"no {what} (key {key})")
    if what == "model":
        return decode_model(a.payload)
    truth = unpack(a.payload, "truth")     # the sim's ground truth (sim/wire.py), read as plain data
    for k in ("layout", "start"):
        if k not in truth:
            raise DemoError(f"sim truth without {k!r}")
    return truth


class _Tee:
    def __init__(self, *streams):
        self.streams = [s for s in streams if s is not None]

    def write(self, text):
        for s in self.streams:
            s.write(text)

    def flush(self):
        for s in self.streams:
            s.flush()


# -- the report --------------------------------------------------------------------------

def _to_world(truth: dict, x: float, y: float) -> tuple[float, float]:
    sx, sy, syaw = truth["start"]
    c, s = math.cos(syaw), math.sin(syaw)
    return sx + c * x - s * y, sy + s * x + c * y


def _f(sym, key):
    return float(sym.attributes[key])


def geometry_errors(model, truth: dict) -> dict:
    """Modelled geometry against the room as built, in cm (None: not modelled)."""
    lay = truth["layout"]
    items = {i["name"]: i for i in lay["items"]}
    errs: dict = {k: None for k in TOLERANCES_CM}
    mugs = [s for s in model.symbols.values() if s.type == "mug"]
    if mugs and "x" in mugs[0].attributes:
        m = items["mug"]
        mx, my = _to_world(truth, _f(mugs[0], "x"), _f(mugs[0], "y"))
        true = (m["x"], m["y"], m["dims"]["z"] + m["dims"]["height"] / 2)
        errs["mug_centre_cm"] = 100 * math.dist((mx, my, _f(mugs[0], "z")), true)
        table_id = next((l.dst for l in model.links.values() if l.src == mugs[0].id and l.label == "in"), None)
        t = model.symbols.get(table_id)
        if t is not None and "radius" in t.attributes:
            tx, ty = _to_world(truth, _f(t, "x"), _f(t, "y"))
            true_t = min((i for i in lay["items"] if i["kind"] == "table"),
                         key=lambda i: math.dist((i["x"], i["y"]), (tx, ty)))
            errs["table_radius_cm"] = 100 * abs(_f(t, "radius") - true_t["dims"]["radius"])
    walls = [s for s in model.symbols.values() if s.type == "wall" and "nx" in s.attributes]
    if walls:
        sx, sy, syaw = truth["start"]
        w2, d2 = lay["width"] / 2, lay["depth"] / 2
        # Inner faces: normal into the room, distance from the start position.
        true_walls = [((-1, 0), w2 - sx), ((1, 0), w2 + sx), ((0, -1), d2 - sy), ((0, 1), d2 + sy)]
        worst = 0.0
        for w in walls:
            nx, ny = _f(w, "nx"), _f(w, "ny")
            c, s = math.cos(syaw), math.sin(syaw)
            n = (c * nx - s * ny, s * nx + c * ny)
            _, dist = max(true_walls, key=lambda tw: tw[0][0] * n[0] + tw[0][1] * n[1])
            worst = max(worst, abs(_f(w, "distance") - dist))
        errs["wall_distance_cm"] = 100 * worst
    return {k: None if v is None else round(v, 2) for k, v in errs.items()}


def structure_ok(model) -> bool:
    rooms = [s for s in model.symbols.values() if s.type == "room"]
    if not rooms:
        return False
    walls = [l for l in model.links.values() if l.src == rooms[0].id and l.label == "wall"
             and model.symbols[l.dst].type == "wall"]
    mug_on_table = any(l.label == "in" and model.symbols[l.src].type == "mug" and model.symbols[l.dst].type == "table"
                       for l in model.links.values())
    return len(walls) == 4 and mug_on_table


def report(r: Run, model, truth: dict) -> dict:
    events = [e for e in r.events if e["time"] >= r.t0 and e["event"] in
              ("plan", "proposal_accepted", "proposal_rejected", "mission_achieved", "planner_fallback")]
    rows, plan, planning = [], [], []
    for e in events:
        d = e["detail"]
        if e["event"] == "plan":
            if d.get("status") == "solved" and not plan and d.get("rules"):
                plan = list(d["rules"])
            if d.get("seconds") is not None:
                planning.append(float(d["seconds"]))
            what = f"plan: {d.get('steps')} steps, cost {d.get('cost')} ({d.get('status')})"
            source = d.get("planner") or e["source"]
        elif e["event"] == "proposal_accepted":
            what, source = "+".join(d.get("rules") or ["?"]), d.get("agent", "?")
        elif e["event"] == "proposal_rejected":
            what, source = f"rejected: {d.get('reason', '')[:80]}", d.get("agent", "?")
        else:
            what, source = e["event"].replace("_", " "), e["source"]
        rows.append({"source": source, "event": what, "version": e["version"], "time": round(e["time"] - r.t0, 3)})
    errors = geometry_errors(model, truth)
    achieved = r.achieved_at is not None
    accurate = all(v is not None and v <= TOLERANCES_CM[k] for k, v in errors.items())
    return {"success": achieved and structure_ok(model) and accurate,
            "mission_achieved": achieved, "structure_ok": structure_ok(model), "geometry_ok": accurate,
            "mission_seconds": round(r.achieved_at - r.t0, 3) if achieved else None,
            "plan": plan, "planning_seconds": [round(s, 4) for s in planning], "events": rows,
            "errors": errors, "tolerances_cm": TOLERANCES_CM, "seed": truth["layout"]["seed"],
            "final_version": model.version, "log": str(r.log_path), "settings": str(r.settings_path)}


def render_report(rep: dict) -> str:
    lines = ["", f"{'source':<12} {'event':<58} {'model':>5} {'time (s)':>9}", "-" * 88]
    for row in rep["events"]:
        lines.append(f"{row['source']:<12} {row['event'][:58]:<58} {'v' + str(row['version']):>5} {row['time']:>9.2f}")
    lines.append("-" * 88)
    lines.append(f"plan ({len(rep['plan'])} steps): {', '.join(rep['plan'])}")
    ps = rep["planning_seconds"]
    if ps:
        lines.append(f"planning: {len(ps)} plans, {1000 * sum(ps) / len(ps):.1f} ms mean, "
                     f"{1000 * max(ps):.1f} ms max")
    ms = rep["mission_seconds"]
    lines.append(f"mission: {'achieved in %.1f s' % ms if ms is not None else 'NOT achieved'} "
                 f"(model v{rep['final_version']}, seed {rep['seed']})")
    errs = ", ".join(f"{k} {'-' if v is None else v} (<= {rep['tolerances_cm'][k]:g})"
                     for k, v in rep["errors"].items())
    lines.append(f"geometry: {errs}")
    lines.append(f"result: {'SUCCESS' if rep['success'] else 'FAILURE'}   (component logs: {rep['log']})")
    return "\n".join(lines)


def add_arguments(ap) -> None:
    ap.add_argument("--config", default=str(DEFAULT_CONFIG), help="settings file of the stack (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=0, help="the room's layout (default 0)")
    ap.add_argument("--mug-on", choices=("near", "far"), help="which table holds the mug (default: the seed's)")
    ap.add_argument("--nearest", choices=("table", "chair"), help="what the robot finds closest first")
    ap.add_argument("--speed", type=float, help="motion speed-up of the sim (1: real time; 0: instantaneous)")
    ap.add_argument("--timeout", type=float, default=180.0, help="seconds to wait for the mission (default 180)")
    ap.add_argument("--log", help="write the components' log lines here (default: WORKDIR/demo.log)")
    ap.add_argument("--workdir", help="the run's settings, state and log (default: a new temporary directory)")
    ap.add_argument("--verbose", action="store_true", help="also print the components' log lines")
    ap.add_argument("--set", action="append", default=[], metavar="COMPONENT.KEY=VALUE",
                    help="override a component's setting (e.g. unknown.prefer_tops=false); repeatable")
    ap.add_argument("--json", action="store_true", help="print the report as JSON")


def main(args) -> int:
    """0: success; 1: the run ended but failed (mission or geometry); 2: could not run."""
    import json
    import sys
    opt = Options(Path(args.config), args.seed, args.mug_on, args.nearest, args.speed, args.timeout,
                  Path(args.log) if args.log else None, sys.stderr if args.verbose else None, list(args.set),
                  Path(args.workdir) if args.workdir else None)
    try:
        rep = run(opt)
    except (DemoError, OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("agm demo: interrupted; every component was stopped", file=sys.stderr)
        return 130
    if args.json:
        json.dump(rep, sys.stdout, indent=2)
        print()
    else:
        print(render_report(rep))
    return 0 if rep["success"] else 1
