"""Runtime benchmarks over real Zenoh on loopback (not run by the tests).

    python benchmarks/runtime.py [--rounds 8] [--updates 20000] [--agents 1,4,16]

1. Proposal -> accepted broadcast: a client proposes the next step of the mug plan
   (a one-step change, verified by the planner service) and times until the new model
   arrives on ``agm/<robot>/model``; the reply time is shown too.  The executive is
   restarted on a fresh state directory every 14 steps (the mission's end).
2. Attribute-update throughput: N agent processes put attribute updates on
   ``agm/<robot>/attributes`` as fast as Zenoh takes them; the rate is the executive's
   republished (journaled, fsynced) updates on ``model/attributes`` per second.

Targets (issue 3): proposal -> broadcast p50 <= 3 ms; >= 5,000 updates/s.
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
)

G = ROOT / "grammars"
ROBOT = "benchbot"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Procs:
    def __init__(self, tmp: Path, mode: str = "client"):
        self.tmp = tmp
        self.mode = mode
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.settings = tmp / "bench.toml"
        self.settings.write_text(
            f'robot = "{ROBOT}"\nstate_dir = "{tmp}/state"\n[zenoh]\nendpoint = "{self.endpoint}"\nmode = "{mode}"\n'
            '[[component]]\nname = "router"\nrole = "router"\n'
            f'[[component]]\nname = "executive"\nrole = "executive"\ngrammar = "{G}/mug.aggl"\n'
            f'world = "{G}/mug-world.xml"\nmission = "{G}/mug-mission.aggt"\nsnapshot_every = 20\n'
            f'[[component]]\nname = "planner"\nrole = "planner"\ngrammar = "{G}/mug.aggl"\n')
        self.procs: dict[str, subprocess.Popen] = {}
        self.log = open(tmp / "bench.log", "ab")

    def start(self, role: str, name: str, state: str | None = None) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        if state:
            env["AGM_STATE_DIR"] = state
        self.procs[name] = subprocess.Popen([sys.executable, "-m", f"services.{role}", str(self.settings),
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
            a = node.get_one(k.proposal, payload, timeout=5.0)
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
        pub = s.declare_publisher(Keys(ROBOT).attributes, encoding=zenoh.Encoding("application/msgpack"),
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


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q / 100 * (len(xs) - 1))))]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--updates", type=int, default=20000)
    ap.add_argument("--agents", default="1,4,16")
    ap.add_argument("--mode", choices=["client", "peer"], default="client",
                    help="zenoh mode of every component but the router (peers talk directly)")
    ap.add_argument("--markdown", help="also write the tables to this file")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="agm-bench-") as d:
        ps = Procs(Path(d), args.mode)
        ps.start("router", "router")
        time.sleep(1.0)
        ps.start("planner", "planner")
        node = Node(ROBOT, {"mode": args.mode, "connect": [ps.endpoint]}, "tool", "bench", token=False)
        try:
            r = bench_proposals(ps, node, args.rounds)
            ps.start("executive", "executive", state=str(Path(d) / "state-attr"))
            wait_for(lambda: node.get_one(node.keys.model, timeout=0.5), 30)
            tput = [bench_attributes(ps, node, int(n), args.updates) for n in args.agents.split(",")]
        finally:
            node.close()
            ps.close()
    one, five, fifteen = os.getloadavg()
    rows = [[name, *(f"{pct(xs, q):.2f}" for q in (50, 90, 99)), f"{max(xs):.2f}"]
            for name, xs in (("reply", r["reply"]), ("model broadcast", r["bcast"]))]
    text = "\n".join([
        f"### Proposal -> accepted broadcast ({r['n']} one-step mug proposals, planner-service verify, "
        f"{args.mode} mode; load average {one:.2f} / {five:.2f} / {fifteen:.2f} on {os.cpu_count()} cores)", "",
        table(["", "p50 ms", "p90 ms", "p99 ms", "max ms"], rows), "",
        "### Attribute updates over Zenoh (journaled + fsynced in batches, then republished)", "",
        table(["agents", "sent", "applied", "seconds", "updates/s"],
              [[x["agents"], x["sent"], x["applied"], f"{x['seconds']:.2f}", f"{x['rate']:.0f}"] for x in tput]),
        "", "Targets: broadcast p50 <= 3 ms; >= 5,000 updates/s; applied = sent.", ""])
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
