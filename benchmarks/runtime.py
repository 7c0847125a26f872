"""Runtime benchmarks over real Zenoh on loopback (not run by the tests).

    python benchmarks/runtime.py [--rounds 8] [--updates 20000] [--agents 1,4,16]
                                 [--proposers 1,4,16,64] [--seconds 10]

1. Proposal -> accepted broadcast: a client proposes the next step of the mug plan
   (a one-step change, verified by the planner service) and times until the new model
   arrives on ``agm/<robot>/model``; the reply time is shown too.  The executive is
   restarted on a fresh state directory every 14 steps (the mission's end).
2. Attribute-update throughput: N agent processes put attribute updates on
   ``agm/<robot>/attributes`` as fast as Zenoh takes them; the rate is the executive's
   republished (journaled, fsynced) updates on ``model/attributes`` per second.
3. Proposals from many agents: N agents (a thread and a Zenoh session each, eight to a
   process), each switching its own lamp of a 64-lamp model (a one-step change,
   executive-verified) as fast as it can, all racing for the same model versions.  The
   executive moves one built on an older version onto the model the proposals verified
   before it will make, and commits them in batches (one fsync, one model broadcast and
   one replan per batch); a stale agent waits for the newer model and backs off as the
   SDK does (``agm.runtime.agent.Backoff``).  Then the largest count again, paced.

Targets (issue 3): proposal -> broadcast p50 <= 3 ms; >= 5,000 updates/s.  (Issue 10): at
64 proposers, >= 80 % of one proposer's accepted proposals/s, reply p99 <= 100 ms, every
agent's proposals accepted.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from tables import table

from agm.aggl import load_grammar
from agm.rewrite import Engine
from agm.runtime.agent import apply_step_to_model
from agm.runtime.node import Node
from agm.runtime.protocol import (
    AttributeUpdate,
    Keys,
    Proposal,
    decode_model,
    decode_plan,
    decode_proposal_reply,
    encode_attributes,
    encode_proposal,
    peek_int,
)

G = ROOT / "grammars"
ROBOT = "benchbot"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Procs:
    def __init__(self, tmp: Path, mode: str = "client", grammar: Path = G / "mug.aggl",
                 world: Path = G / "mug-world.xml", mission: Path = G / "mug-mission.aggt"):
        self.tmp = tmp
        self.mode = mode
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.settings = tmp / "bench.toml"
        self.settings.write_text(
            f'robot = "{ROBOT}"\nstate_dir = "{tmp}/state"\n[zenoh]\nendpoint = "{self.endpoint}"\nmode = "{mode}"\n'
            '[[component]]\nname = "router"\nrole = "router"\n'
            f'[[component]]\nname = "executive"\nrole = "executive"\ngrammar = "{grammar}"\n'
            f'world = "{world}"\nmission = "{mission}"\n'
            f'[[component]]\nname = "planner"\nrole = "planner"\ngrammar = "{grammar}"\n')
        self.procs: dict[str, subprocess.Popen] = {}
        self.log = open(tmp / "bench.log", "ab")

    def start(self, role: str, name: str, state: str | None = None) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        if state:
            env["AGM_STATE_DIR"] = state
        self.procs[name] = subprocess.Popen([sys.executable, "-m", f"agm_services.{role}", str(self.settings),
                                             "--name", name], cwd=ROOT, env=env, stdout=self.log,
                                            stderr=subprocess.STDOUT)

    def stop(self, name: str) -> None:
        p = self.procs.pop(name)
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()

    def close(self) -> None:
        for n in list(self.procs)[::-1]:
            self.stop(n)


def wait_for(pred, timeout: float):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(0.01)
    raise TimeoutError


def bench_proposals(ps: Procs, node: Node, rounds: int) -> dict:
    k = node.keys
    engine = Engine(load_grammar(G / "mug.aggl"))
    arrived: dict[int, float] = {}
    node.subscribe(k.model, lambda s: arrived.setdefault(decode_model(s.payload.to_bytes()).version,
                                                         time.perf_counter()))
    bcast, reply = [], []
    for r in range(rounds):
        ps.start("executive", "executive", state=str(ps.tmp / f"state-{r}"))

        def plan_for(v):
            a = node.get_one(k.plan, timeout=1.0)
            p = decode_plan(a.payload) if a is not None and a.ok else None
            return p if p is not None and p.model_version == v and p.status == "solved" else None
        wait_for(lambda: plan_for(0), 30)
        arrived.clear()
        model = decode_model(node.get_one(k.model).payload)
        while True:
            p = wait_for(lambda: plan_for(model.version), 10)
            if not p.steps:
                break
            nxt = apply_step_to_model(engine, model, p.steps[0])
            payload = encode_proposal(Proposal("bench", model.version, nxt))
            t0 = time.perf_counter()
            a = node.get_one(k.proposal("bench"), payload, timeout=5.0)
            t1 = time.perf_counter()
            rep = decode_proposal_reply(a.payload)
            assert rep.accepted, rep
            t2 = wait_for(lambda: arrived.get(rep.version), 5)
            reply.append((t1 - t0) * 1000)
            bcast.append((t2 - t0) * 1000)
            model = decode_model(node.get_one(k.model).payload)
        ps.stop("executive")
    return {"n": len(bcast), "bcast": bcast, "reply": reply}


def _agent_proc(endpoint: str, name: str, count: int, start_at: float, q) -> None:
    import zenoh

    from agm.runtime.config import zenoh_config
    with zenoh.open(zenoh_config({"mode": "client", "connect": [endpoint]})) as s:
        pub = s.declare_publisher(Keys(ROBOT).attributes(name), encoding=zenoh.Encoding("application/msgpack"),
                                  congestion_control=zenoh.CongestionControl.BLOCK)
        msgs = [encode_attributes(AttributeUpdate(name, {1: {"pose": f"{i},{i},0"}})) for i in range(count)]
        while time.time() < start_at:
            time.sleep(0.001)
        for m in msgs:
            pub.put(m)
        pub.undeclare()
        q.put(name)


def bench_attributes(ps: Procs, node: Node, agents: int, total: int) -> dict:
    k = node.keys
    got = [0]
    first, last = [0.0], [0.0]
    lock = threading.Lock()

    def on(sample):
        with lock:
            if got[0] == 0:
                first[0] = time.perf_counter()
            got[0] += 1
            last[0] = time.perf_counter()
    node.subscribe(k.model_attributes, on)
    time.sleep(0.3)
    per = total // agents
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    start_at = time.time() + 3.0
    procs = [ctx.Process(target=_agent_proc, args=(ps.endpoint, f"a{i}", per, start_at, q)) for i in range(agents)]
    for p in procs:
        p.start()
    while time.time() < start_at:
        time.sleep(0.001)
    t0 = time.perf_counter()
    try:
        wait_for(lambda: got[0] >= per * agents, 20)
    except TimeoutError:
        pass
    for p in procs:
        p.join(timeout=10)
    t_end = last[0]
    return {"agents": agents, "sent": per * agents, "applied": got[0], "seconds": t_end - t0,
            "rate": got[0] / (t_end - t0) if t_end > t0 else 0.0}


LAMPS = """name=lamps
===
types
{
	(room)
	(lamp)
	(lit)
}
===
switchOn : active(1)
{
	{
		l:lamp(0,0)
	}
	=>
	{
		l:lit(0,0)
	}
}

switchOff : active(1)
{
	{
		l:lit(0,0)
	}
	=>
	{
		l:lamp(0,0)
	}
}
"""
ROOM = 1000   # the lamps' room; the mission only asks for it, so every plan is empty


def lamp_files(tmp: Path, lamps: int = 64) -> tuple[Path, Path, Path]:
    """The lamps grammar, a world of ``lamps`` lamps in one room, and a mission always achieved."""
    from agm.model import WorldModel
    from agm.worldio import world_to_json
    w = WorldModel()
    w.add_symbol(ROOM, "room")
    for i in range(1, lamps + 1):
        w.add_symbol(i, "lamp")
        w.add_link(i, ROOM, "in")
    paths = tmp / "lamps.aggl", tmp / "lamps-world.json", tmp / "lamps-mission.aggt"
    paths[0].write_text(LAMPS)
    paths[1].write_text(world_to_json(w))
    paths[2].write_text(f"{{ {ROOM}:room }}\n")
    return paths


def _proposer(endpoint: str, name: str, lamp: int, start_at, seconds: float, backoff_on: bool, pace: float,
              q) -> None:
    """One agent: switch lamp ``lamp`` on or off, propose, and again, until ``seconds`` are
    up: at once (``pace`` 0) or after a random pause of ``pace`` s on average (the first
    proposal too, so that the paced agents do not all start with one burst).  After each
    reply it waits for the model the reply names and backs off (the SDK's Backoff)."""
    import random

    from agm.runtime.agent import Backoff
    with Node(ROBOT, {"mode": "client", "connect": [endpoint]}, "tool", name, token=False) as node:
        k = node.keys
        cv = threading.Condition()
        latest: list = [-1, b""]     # the newest model's version and bytes, decoded only to propose on

        def on_model(payload: bytes) -> None:
            v = peek_int(payload, "version")
            with cv:
                if v is not None and v > latest[0]:
                    latest[:] = [v, payload]
                    cv.notify_all()
        node.subscribe(k.model, lambda s: on_model(s.payload.to_bytes()))
        a = node.get_one(k.model, timeout=5.0)
        on_model(a.payload)
        backoff = Backoff(random.Random(lamp))
        # One proposal before the run, on a version the executive does not have (answered
        # stale at once, nothing changes): an agent's first query on its proposal key sets up
        # the way there and back, a cost of its start-up, not of the load measured.
        node.get_one(k.proposal(name), encode_proposal(Proposal(name, 2**40, decode_model(a.payload))), timeout=5.0)
        replies: list[tuple[float, str, float]] = []     # (reply ms, code, s into the run when sent)
        waits: list[float] = []                   # ms from first attempt to acceptance
        q.put("ready")
        # every proposer is up: all start at once (the start is set a second ahead; 64 threads
        # polling the shared value every millisecond would load both cores into the run)
        while start_at.value == 0:
            time.sleep(0.05)
        begin = start_at.value
        time.sleep(max(0.0, begin - time.time()))
        end = begin + seconds
        first = None
        if pace:
            time.sleep(backoff.rng.expovariate(1 / pace))
        while time.time() < end:
            with cv:
                payload = latest[1]
            model = decode_model(payload)
            mine = model.copy()
            mine.symbols[lamp].type = "lit" if mine.symbols[lamp].type == "lamp" else "lamp"
            t0 = time.perf_counter()
            first = first or t0
            a = node.get_one(k.proposal(name), encode_proposal(Proposal(name, model.version, mine)), timeout=5.0)
            t1 = time.perf_counter()
            reply = decode_proposal_reply(a.payload) if a is not None and a.ok else None
            code = reply.code if reply is not None else "no reply"
            replies.append(((t1 - t0) * 1000, code, time.time() - begin - (t1 - t0)))
            if code == "accepted":
                waits.append((t1 - first) * 1000)
                first = None
            # the model it said (ours, or a later one): our next change is made on it
            seen = max(model.version + 1, reply.version if reply is not None else 0)
            wait_until = time.monotonic() + 1.0
            with cv:
                while latest[0] < seen and time.monotonic() < wait_until:
                    cv.wait(0.05)
            pause = backoff.after(code) if backoff_on else 0.0
            time.sleep(max(pause, backoff.rng.expovariate(1 / pace) if pace else 0.0))
        q.put({"name": name, "replies": replies, "waits": waits})


def cpu_seconds(pids) -> float:
    tot = 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                x = f.read().split(")")[1].split()
            tot += int(x[11]) + int(x[12])
        except OSError:
            pass
    return tot / os.sysconf("SC_CLK_TCK")


def _proposers(endpoint: str, lamps: list[int], start_at, seconds: float, backoff_on: bool, pace: float,
               q) -> None:
    """One process hosting several agents, a thread and a Zenoh session each (64 processes
    would measure the 2-core machine's scheduler more than the executive)."""
    threads = [threading.Thread(target=_proposer, args=(endpoint, f"a{i}", i, start_at, seconds, backoff_on, pace,
                                                        q)) for i in lamps]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def bench_contention(tmp: Path, proposers: list[int], seconds: float, backoff: bool = True) -> list[dict]:
    """Each count as fast as the agents can; after one agent's run, the largest count again,
    paced to offer 80 % of what the one agent got (the latency of a load the system can take)."""
    grammar, world, mission = lamp_files(tmp)
    out: list[dict] = []
    runs = [(n, 0.0) for n in proposers]
    for n, pace in runs:
        if n == 1 and pace == 0.0 and max(proposers) > 1:
            runs.append((max(proposers), -1.0))      # paced, once the one agent's rate is known
        if pace < 0:
            pace = max(proposers) / (0.8 * next(x["rate"] for x in out if x["agents"] == 1))
        run_dir = tmp / f"lamps-{n}{'-paced' if pace else ''}"
        run_dir.mkdir()
        ps = Procs(run_dir, grammar=grammar, world=world, mission=mission)
        ps.start("router", "router")
        time.sleep(1.0)
        ps.start("planner", "planner")
        ps.start("executive", "executive")
        node = Node(ROBOT, {"mode": "client", "connect": [ps.endpoint]}, "tool", "bench", token=False)
        try:
            wait_for(lambda: node.get_one(node.keys.plan, timeout=0.5), 30)
            ctx = mp.get_context("spawn")
            q = ctx.Queue()
            start_at = ctx.Value("d", 0.0)
            hosts = min(n, 8)
            procs = [ctx.Process(target=_proposers, args=(ps.endpoint, list(range(1 + h, n + 1, hosts)), start_at,
                                                          seconds, backoff, pace, q)) for h in range(hosts)]
            for p in procs:
                p.start()
            for _ in range(n):
                assert q.get(timeout=120) == "ready"
            start_at.value = time.time() + 1.0
            groups = {"agents": [p.pid for p in procs], **{k: [v.pid] for k, v in ps.procs.items()}}
            time.sleep(max(0.0, start_at.value - time.time()))
            cpu0 = {k: cpu_seconds(v) for k, v in groups.items()}      # CPU time spent while they run
            time.sleep(seconds)
            cpu = {k: cpu_seconds(v) - cpu0[k] for k, v in groups.items()}
            res = [q.get(timeout=seconds + 60) for _ in range(n)]
            for p in procs:
                p.join(timeout=10)
        finally:
            node.close()
            ps.close()
        replies = [r for x in res for r in x["replies"]]
        accepted = [x["waits"] for x in res]
        n_accepted = sum(map(len, accepted))
        out.append({"agents": n, "pace": pace, "cpu": cpu, "accepted": n_accepted, "rate": n_accepted / seconds,
                    "stale": sum(c == "stale" for _, c, _ in replies),
                    "other": sum(c not in ("stale", "accepted") for _, c, _ in replies),
                    "reply": [ms for ms, _, _ in replies], "wait": [w for ws in accepted for w in ws],
                    "reply_steady": [ms for ms, _, at in replies if at >= WARM_UP],
                    "served": sum(bool(ws) for ws in accepted), "min": min(map(len, accepted))})
    return out


WARM_UP = 1.0   # s: the start of a run, left out of the steady-state column


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q / 100 * (len(xs) - 1))))]


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} / {five:.2f} / {fifteen:.2f} on {os.cpu_count()} cores"


def bench_one_agent(tmp: Path, args, run: set[str]) -> list[str]:
    """Sections 1 and 2: their tables."""
    ps = Procs(tmp, args.mode)
    ps.start("router", "router")
    time.sleep(1.0)
    ps.start("planner", "planner")
    node = Node(ROBOT, {"mode": args.mode, "connect": [ps.endpoint]}, "tool", "bench", token=False)
    try:
        r = bench_proposals(ps, node, args.rounds) if "proposals" in run else None
        tput = []
        if "attributes" in run:
            ps.start("executive", "executive", state=str(tmp / "state-attr"))
            wait_for(lambda: node.get_one(node.keys.model, timeout=0.5), 30)
            tput = [bench_attributes(ps, node, int(n), args.updates) for n in args.agents.split(",")]
    finally:
        node.close()
        ps.close()
    out = []
    if r is not None:
        rows = [[name, *(f"{pct(xs, q):.2f}" for q in (50, 90, 99)), f"{max(xs):.2f}"]
                for name, xs in (("reply", r["reply"]), ("model broadcast", r["bcast"]))]
        out += [f"### Proposal -> accepted broadcast ({r['n']} one-step mug proposals, executive-verified, "
                f"{args.mode} mode; {load()})", "",
                table(["", "p50 ms", "p90 ms", "p99 ms", "max ms"], rows), "",
                "Target: broadcast p50 <= 3 ms.", ""]
    if tput:
        out += ["### Attribute updates over Zenoh (journaled + fsynced in batches, then republished)", "",
                table(["agents", "sent", "applied", "seconds", "updates/s"],
                      [[x["agents"], x["sent"], x["applied"], f"{x['seconds']:.2f}", f"{x['rate']:.0f}"]
                       for x in tput]),
                "", "Targets: >= 5,000 updates/s; applied = sent.", ""]
    return out


def contention_table(res: list[dict], args) -> str:
    base = next((x["rate"] for x in res if x["agents"] == 1 and not x["pace"]), None)

    def ms(xs, q):
        return f"{pct(xs, q):.0f}" if xs else "-"

    rows = [[f"{x['agents']}" + (f", paced ({x['pace']:.2f} s)" if x["pace"] else ""), f"{x['rate']:.0f}",
             f"{100 * x['rate'] / base:.0f} %" if base else "-", ms(x["reply"], 50), ms(x["reply"], 99),
             ms(x["reply_steady"], 99),
             ms(x["wait"], 50), ms(x["wait"], 99), f"{x['stale'] / max(1, x['accepted']):.1f}",
             f"{x['served']} / {x['agents']}", x["min"], x["other"],
             " / ".join(f"{1000 * x['cpu'][k] / max(1, x['accepted']):.1f}"
                        for k in ("agents", "router", "executive", "planner"))]
            for x in res]
    return "\n".join([
        f"### Proposals from many agents ({args.seconds:g} s each, one-step lamp switches on a 64-lamp model, "
        f"executive-verified, {'back-off' if not args.no_backoff else 'no back-off'}; {load()})", "",
        table(["agents", "accepted/s", "of 1 agent", "reply p50 ms", "reply p99 ms",
               f"reply p99 ms after {WARM_UP:g} s", "to accept p50 ms",
               "to accept p99 ms", "stale per accept", "agents served", "fewest accepted", "errors",
               "CPU ms per accept (agents / router / executive / planner)"], rows), "",
        "Each agent makes one proposal before the run (on a version the executive does not have: answered "
        "stale, nothing changes; its session's first query is a start-up cost), then proposes as soon as it "
        "holds the model its last reply named (*paced*: after a random "
        "pause of that mean, the first one too, so that the agents together offer 80 % of what one agent got). "
        "*reply*: one proposal's round trip, whatever its answer (*after 1 s*: of the proposals sent after "
        "the run's first second, its start-up left out); *to accept*: from an agent's first try of a "
        "change to its acceptance, stale retries included; *errors*: no reply, or an error reply; *CPU*: "
        "of the agents' processes and of each service, over the run, per accepted proposal. Targets: at 64 "
        "agents >= 80 % of one agent's accepted/s, reply p99 <= 100 ms, every agent served.", ""])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--updates", type=int, default=20000)
    ap.add_argument("--agents", default="1,4,16")
    ap.add_argument("--mode", choices=["client", "peer"], default="client",
                    help="zenoh mode of every component but the router (peers talk directly)")
    ap.add_argument("--proposers", default="1,4,16,64", help="agent processes racing to propose (section 3)")
    ap.add_argument("--seconds", type=float, default=10.0, help="how long each proposer count runs")
    ap.add_argument("--no-backoff", action="store_true", help="proposers retry at once after a stale reply")
    ap.add_argument("--only", choices=["proposals", "attributes", "contention"], help="run one section")
    ap.add_argument("--markdown", help="also write the tables to this file")
    args = ap.parse_args()
    run = {args.only} if args.only else {"proposals", "attributes", "contention"}
    parts = []
    with tempfile.TemporaryDirectory(prefix="agm-bench-") as d:
        if run & {"proposals", "attributes"}:
            parts += bench_one_agent(Path(d), args, run)
        if "contention" in run:
            res = bench_contention(Path(d), [int(n) for n in args.proposers.split(",")], args.seconds,
                                   not args.no_backoff)
            parts.append(contention_table(res, args))
    text = "\n".join(parts)
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
