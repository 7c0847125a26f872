"""Seeded random generator of small AGM cases for the conformance suite (the original AGM as oracle).

    python tools/conformance_gen.py --seed 0 --count 600 --out DIR [--without FEATURE,...]

writes DIR/case-0000/{grammar.aggl,world.xml,mission.aggt}, ... Case i is drawn from its own
generator, seeded by (seed, i): the same whatever --count is.

A case is a typed grammar (2-4 types, some with parents, sometimes one with two; 2-5 rules of 1-3
nodes a side that create, delete and retype symbols, add and remove links, with negated links on
either side, now and then a precondition or an effect), a world of 2-5 symbols in which one or two
rules' left-hand sides are planted, and a mission: a pattern over constants (existing ids) and
variables, negated links sometimes, a precondition sometimes.

The original planner is slow (it expands a state again for every path that reaches it before its
first expansion, a few dozen a second), lets the world grow by at most 5 symbols and tells states
apart by their ids. A model of its search space here (its rewrite, effect and precondition semantics
for the forms generated, ids as it gives them) must stay within MAX_STATES states and MAX_STEPS rule
applications, or the case is drawn again; so the original solves or exhausts each in a few seconds.
Most missions are a pattern of a state of that space (solvable, unless a precondition or an added
link rules it out); the rest are random patterns (mostly unsolvable).

Only what both parsers accept, and both planners read alike, is written (see
tests/conformance/constructs/ for the rest): the original needs the `name=` header, a `types`
section, integer costs, a graph's nodes before its links and one formula per precondition/effect
block; its code generator gets `and` and `when` wrong under a `not` or an `or` in a precondition,
refuses `or` in an effect, and crashes on `exists`, on `eq` in preconditions, on effect create/delete and on a
mission constant that a rule deletes; `success`, `dormant`, combo and hierarchical rules and effects
on deleted symbols are left out too.
"""

from __future__ import annotations

import argparse
import random
from pathlib import Path

TYPE_NAMES = ["ta", "tb", "tc", "td"]
LABELS = ["lk", "at", "in"]
LHS_VARS = ["a", "b", "c"]
MISSION_VARS = ["x", "y", "z"]
MAX_STATES = 60    # bounds on the original's state space (see above)
MAX_STEPS = 150
MAX_GROWTH = 5     # the original's limit on world growth

# Probabilities of the optional features (--without sets one to 0).
FEATURES = {
    "precondition": 0.15,           # a rule precondition
    "effect": 0.15,                 # a rule effect
    "mission_precondition": 0.12,
    "create": 0.3,                  # per rule: it creates a symbol
    "delete": 0.12,                 # per LHS node: the rule deletes it
    "retype": 0.12,                 # per kept node: the rule retypes it
    "lhs_negation": 0.3,            # per LHS link
    "mission_negation": 0.2,        # per mission link
    "passive": 0.05,                # per rule
    "reachable_mission": 0.8,       # the mission is drawn from a reachable state
    "rhs_negation": 0.08,           # per link: negated on the RHS (RHS only, or the LHS has it positive)
}


class Case:
    """One random case: types, rules, world, mission; *_text() give the files."""

    def __init__(self, rng: random.Random, name: str, features: dict[str, float]):
        self.rng, self.name, self.p = rng, name, features
        for _ in range(100):
            self.types, self._sub = self._types(), {}
            self.rules = [self._rule(f"rule{i}") for i in range(rng.randint(2, 5))]
            self.world = self._world()
            self.states = explore(self, self.world)
            if self.states is not None:
                break
        self.mission = self._mission()

    def chance(self, feature: str) -> bool:
        return self.rng.random() < self.p[feature]

    # -- types ---------------------------------------------------------------
    def _types(self) -> dict[str, list[str]]:
        rng, types = self.rng, {}
        for i, t in enumerate(TYPE_NAMES[: rng.randint(2, 4)]):
            earlier = list(types)
            if i >= 2 and rng.random() < 0.3:
                types[t] = sorted(rng.sample(earlier, 2))
            elif i >= 1 and rng.random() < 0.5:
                types[t] = [rng.choice(earlier)]
            else:
                types[t] = []
        return types

    def ancestors(self, t: str) -> set[str]:
        out = {t}
        for p in self.types.get(t, ()):
            out |= self.ancestors(p)
        return out

    def subtypes(self, t: str) -> set[str]:
        if t not in self._sub:
            self._sub[t] = {s for s in self.types if t in self.ancestors(s)}
        return self._sub[t]

    # -- rules ---------------------------------------------------------------
    def _links(self, nodes: list[str], count: int, neg: str | None, avoid=()) -> list[tuple]:
        """Up to `count` new distinct random links (src, dst, label, negated) among `nodes`."""
        rng, out, seen = self.rng, [], {l[:3] for l in avoid}
        for _ in range(count * 10):
            if len(out) == count:
                break
            s, d = rng.choice(nodes), rng.choice(nodes)
            if s == d and len(nodes) > 1 and rng.random() < 0.7:
                continue
            link = (s, d, rng.choice(LABELS))
            if link not in seen:
                seen.add(link)
                out.append(link + (bool(neg) and self.chance(neg),))
        return out

    def _rule(self, name: str) -> dict:
        rng = self.rng
        lhs = {v: rng.choice(list(self.types)) for v in LHS_VARS[: rng.randint(1, 3)]}
        names = list(lhs)
        # the LHS nodes are connected (matches follow the world's links), plus a few more links
        lhs_links = []
        for i, v in enumerate(names[1:], 1):
            u = names[rng.randrange(i)]
            lhs_links.append(((u, v) if rng.random() < 0.5 else (v, u)) + (rng.choice(LABELS), False))
        lhs_links += self._links(names, rng.randint(0, 2), "lhs_negation", lhs_links)
        kept = [v for v in lhs if not self.chance("delete")] or [rng.choice(names)]
        rhs = {v: lhs[v] for v in kept}
        for v in kept:
            if self.chance("retype"):
                rhs[v] = rng.choice([t for t in self.types if t != lhs[v]])
        rhs_links = []
        for s, d, label, neg in lhs_links:
            if s not in rhs or d not in rhs:
                continue
            r = rng.random()
            if neg:  # absent before: add it, keep requiring it absent, or forget it
                if r < 0.5:
                    rhs_links.append((s, d, label, False))
                elif r < 0.8:
                    rhs_links.append((s, d, label, True))
            elif r < 0.6:
                rhs_links.append((s, d, label, False))
            elif self.chance("rhs_negation"):
                rhs_links.append((s, d, label, True))
        created = []
        if len(rhs) < 3 and self.chance("create"):
            created = ["n"]
            rhs["n"] = rng.choice(list(self.types))
            k = rng.choice(kept)
            rhs_links.append(("n", k, rng.choice(LABELS), False) if rng.random() < 0.5 else
                             (k, "n", rng.choice(LABELS), False))
            if rng.random() < 0.7:  # a guard: each match creates once
                guard = (k, k, rng.choice(LABELS))
                if guard not in {l[:3] for l in lhs_links}:
                    lhs_links.append(guard + (True,))
                    rhs_links.append(guard + (False,))
        rhs_links += self._links(list(rhs), rng.randint(0, 2 - len(created)), "rhs_negation",
                                 lhs_links + rhs_links)
        if rhs == lhs and _positive(rhs_links) == _positive(lhs_links):  # make it do something
            rhs_links += self._links(list(rhs), 1, None, lhs_links + rhs_links)
        rule = {"name": name, "cost": rng.randint(1, 5), "active": not self.chance("passive"),
                "lhs": (lhs, lhs_links), "rhs": (rhs, rhs_links), "precondition": None, "effect": None}
        if self.chance("precondition"):
            rule["precondition"] = self.condition(names, 2, top=True, when=True)
        if self.chance("effect"):
            rule["effect"] = self._effect(names, kept + created)
        return rule

    # -- formulas --------------------------------------------------------------
    def atom(self, a: list[str], b: list[str] | None = None) -> str:
        return f"({self.rng.choice(LABELS)} {self.rng.choice(a)} {self.rng.choice(b or a)})"

    def condition(self, vars_: list[str], depth: int, top: bool = False, when: bool = False) -> str:
        """A random condition over vars_ in the forms the original's code generator gets right:
        links, =, not, or and forall (one variable) anywhere; and (when, if `when`) on top or as a
        forall's body only."""
        rng = self.rng
        kinds = ["atom", "atom"] + (["eq"] if len(vars_) > 1 else [])
        kinds += (["not", "or", "forall"] if depth > 0 else []) + (["and"] if top else [])
        kinds += ["when"] if top and when else []
        k = rng.choice(kinds)
        sub = lambda: self.condition(vars_, depth - 1)  # noqa: E731
        if k == "atom":
            return self.atom(vars_)
        if k == "eq":
            a, b = rng.sample(vars_, 2)
            return f"(= {a} {b})"
        if k == "not":
            return f"(not {sub()})"
        if k in ("and", "or", "when"):
            return f"({k} {sub()} {sub()})"
        v = rng.choice(vars_)
        body = rng.choice([self.atom(["q"], vars_), self.atom(vars_, ["q"])])
        body = rng.choice([body, f"(not {body})", f"(when {self.atom(vars_)} {body})",
                           f"(or (= q {v}) {body})", f"(and {self.atom(vars_)} {body})"])
        return f"(forall q:{rng.choice(list(self.types))} {body})"

    def _effect(self, lhs_vars: list[str], rhs_vars: list[str]) -> str:
        """Link additions and deletions over surviving symbols, conditional (when) or over a forall, and
        now and then a retype."""
        rng, parts = self.rng, []
        for _ in range(rng.randint(1, 2)):
            k = rng.choice(["add", "del", "when", "forall"] * 3 + ["retype"])
            lit = self.atom(rhs_vars)
            lit = lit if k != "del" and rng.random() < 0.5 else f"(not {lit})"
            if k == "retype":
                lit = f"(retype {rng.choice(rhs_vars)} {rng.choice(list(self.types))})"
            elif k == "when":
                vs = [v for v in lhs_vars if v in rhs_vars]
                cond = rng.choice([self.atom(vs), f"(not {self.atom(vs)})", f"(and {self.atom(vs)} {self.atom(vs)})"]
                                  + ([f"(= {vs[0]} {vs[-1]})", f"(eq {vs[0]} {vs[-1]})", f"(not (= {vs[0]} {vs[-1]}))"]
                                     if len(vs) > 1 else []))
                lit = f"(when {cond} {lit})"
            elif k == "forall":
                lab, other = rng.choice(LABELS), rng.choice(rhs_vars)
                cond = f"({lab} q {other})" if rng.random() < 0.5 else f"({lab} {other} q)"
                lit = rng.choice([f"(when {cond} (not {cond}))", f"({rng.choice(LABELS)} q {other})",
                                  f"(when {cond} {self.atom(['q'], rhs_vars)})"])
                lit = f"(forall q:{rng.choice(list(self.types))} {lit})"
            parts.append(lit)
        return parts[0] if len(parts) == 1 else f"(and {' '.join(parts)})"

    # -- world and mission -----------------------------------------------------
    def _world(self) -> tuple[dict[str, str], frozenset]:
        """2-5 symbols, a few random links, and the LHS of one or two rules planted in it."""
        rng = self.rng
        ids = [str(i) for i in range(1, rng.randint(2, 5) + 1)]
        if rng.random() < 0.2:  # a gap in the ids
            ids[-1] = str(int(ids[-1]) + rng.randint(1, 3))
        symbols = {i: rng.choice(list(self.types)) for i in ids}
        links = {l[:3] for l in self._links(ids, rng.randint(0, 3), None)}
        for r in rng.sample(self.rules, min(len(self.rules), rng.randint(1, 2))):
            lhs, lhs_links = r["lhs"]
            if len(lhs) > len(ids):
                continue
            b = dict(zip(lhs, rng.sample(ids, len(lhs))))
            for v, t in lhs.items():
                symbols[b[v]] = rng.choice(sorted(self.subtypes(t)))
            for s, d, label, neg in lhs_links:
                (links.discard if neg else links.add)((b[s], b[d], label))
        return symbols, frozenset(links)

    def _mission(self) -> dict:
        rng, states = self.rng, self.states or []
        safe = set.intersection(*(set(s[0]) for s in states)) if states else set()  # constants: never deleted
        reachable = states[1:]
        for _ in range(20):
            if reachable and self.chance("reachable_mission"):
                nodes, links = self._pattern_in(rng.choice(reachable), safe)
                if rng.random() < 0.25:  # and one more link, present or absent: maybe unreachable
                    links += [l[:3] + (rng.random() < 0.5,) for l in self._links(list(nodes), 1, None, links)]
            else:
                nodes, links = self._random_pattern(safe)
            if not match(self, nodes, links, *self.world):  # not achieved from the start
                break
        pre = None
        if any(not n.isdigit() for n in nodes) and self.chance("mission_precondition"):
            pre = self.condition(list(nodes), 1, top=True, when=True)
        return {"nodes": nodes, "links": links, "precondition": pre}

    def _pattern_in(self, state, safe) -> tuple[dict, list]:
        """A pattern that holds in `state`: 1-3 of its symbols (linked where it can) and their links."""
        rng, (symbols, links) = self.rng, state
        links = sorted(links)
        picked = list(rng.choice(links)[:2]) if links and rng.random() < 0.8 else []
        picked = list(dict.fromkeys(picked)) or [rng.choice(sorted(symbols))]
        while len(picked) < rng.randint(1, 3):
            near = sorted({e for l in links for e in l[:2] if picked[-1] in l[:2]} - set(picked))
            picked.append(rng.choice(near or sorted(set(symbols) - set(picked)) or picked))
        picked = list(dict.fromkeys(picked))
        names, free = {}, iter(MISSION_VARS)
        for i in picked:
            names[i] = i if i in safe and rng.random() < 0.4 else next(free)
        nodes = {names[i]: rng.choice(sorted(self.ancestors(symbols[i]))) for i in picked}
        held = [(names[s], names[d], label, False) for s, d, label in links if s in names and d in names]
        out = rng.sample(held, min(len(held), rng.randint(1, 2)))
        if self.chance("mission_negation"):
            absent = [l for l in self._links(list(nodes), 1, None) if l not in held]
            out += [l[:3] + (True,) for l in absent]
        return nodes, out

    def _random_pattern(self, safe) -> tuple[dict, list]:
        rng, nodes = self.rng, {}
        for v in MISSION_VARS[: rng.randint(1, 3)]:
            free = sorted(safe - set(nodes))
            if free and rng.random() < 0.4:
                c = rng.choice(free)
                nodes[c] = rng.choice(sorted(self.ancestors(self.world[0][c])))
            else:
                nodes[v] = rng.choice(list(self.types))
        links = self._links(list(nodes), rng.randint(1, 3), "mission_negation")
        if links and all(l[3] for l in links):
            links[0] = links[0][:3] + (False,)
        return nodes, links

    # -- text ------------------------------------------------------------------
    def graph_text(self, nodes: dict[str, str], links: list[tuple], indent: str, coords: bool) -> str:
        lines = [f"{indent}{v}:{t}" + (f"({i * 120},0)" if coords else "") for i, (v, t) in enumerate(nodes.items())]
        lines += [f"{indent}{s}->{d}({label})" + ("*" if neg else "") for s, d, label, neg in links]
        return "\n".join(lines)

    def grammar_text(self) -> str:
        out = [f"name={self.name.replace('-', '_')}", "===", "types", "{"]
        out += [f"\t({t}" + (f" : {' '.join(ps)}" if ps else "") + ")" for t, ps in self.types.items()]
        out += ["}", "==="]
        for r in self.rules:
            coords = self.rng.random() < 0.7
            out += ["", f"{r['name']} : {'active' if r['active'] else 'passive'}({r['cost']})", "{", "\t{",
                    self.graph_text(*r["lhs"], "\t\t", coords), "\t}", "\t=>", "\t{",
                    self.graph_text(*r["rhs"], "\t\t", coords), "\t}"]
            for block in ("precondition", "effect"):
                if r[block]:
                    out += [f"\t{block}", "\t{", f"\t\t{r[block]}", "\t}"]
            out.append("}")
        return "\n".join(out) + "\n"

    def world_text(self) -> str:
        symbols, links = self.world
        out = ["<AGMModel>"]
        out += [f'\t<symbol id="{i}" type="{t}" x="{int(i) * 100}" y="0" />' for i, t in symbols.items()]
        out += [f'\t<link src="{s}" dst="{d}" label="{label}" />' for s, d, label in sorted(links)]
        return "\n".join(out + ["</AGMModel>"]) + "\n"

    def mission_text(self) -> str:
        m = self.mission
        out = ["{", self.graph_text(m["nodes"], m["links"], "\t", self.rng.random() < 0.5), "}"]
        if m["precondition"]:
            out += ["precondition", "{", f"\t{m['precondition']}", "}"]
        return "\n".join(out) + "\n"


# -- a model of the original's search space ---------------------------------------------------------

def _positive(links) -> set:
    return {l[:3] for l in links if not l[3]}


def match(case: Case, nodes: dict[str, str], links: list[tuple], symbols: dict, world_links) -> list[dict]:
    """Injective matches {node: id} of a pattern; numeric node names are constants."""
    order, out = list(nodes), []

    def ok(b):
        return all(((b[s], b[d], l) in world_links) != neg for s, d, l, neg in links if s in b and d in b)

    def rec(i, b):
        if i == len(order):
            out.append(dict(b))
            return
        v = order[i]
        for sid in ([v] if v.isdigit() else sorted(symbols)):
            if sid in symbols and sid not in b.values() and symbols[sid] in case.subtypes(nodes[v]):
                b[v] = sid
                if ok(b):
                    rec(i + 1, b)
                del b[v]
    rec(0, {})
    return out


def apply(case: Case, rule: dict, b: dict, symbols: dict, world_links) -> tuple[dict, frozenset]:
    """The world after `rule` at match `b`, with ids as the original gives them (one past the largest),
    its effect applied in the order written, conditions read before the rule, forall after the rewrite."""
    (lhs, lhs_links), (rhs, rhs_links) = rule["lhs"], rule["rhs"]
    before, symbols, b = (symbols, world_links), dict(symbols), dict(b)
    for v in rhs:  # created before the deletions, as the original does
        if v not in lhs:
            b[v] = str(max(int(i) for i in symbols) + 1 if symbols else 1)
            symbols[b[v]] = rhs[v]
    for v in lhs:
        if v not in rhs:
            del symbols[b[v]]
        elif rhs[v] != lhs[v]:
            symbols[b[v]] = rhs[v]
    # as the original: links of one side missing from the other (negation included) are deleted, then
    # those of the RHS are added, negated or not
    gone, new = {l[:3] for l in lhs_links if l not in rhs_links}, {l[:3] for l in rhs_links if l not in lhs_links}
    links = {l for l in world_links if l[0] in symbols and l[1] in symbols}
    links -= {(b[s], b[d], l) for s, d, l in gone}
    links |= {(b[s], b[d], l) for s, d, l in new}
    if rule["effect"]:
        _effect(case, _sexpr(rule["effect"]), b, (before, dict(symbols)), symbols, links)
    return symbols, frozenset(links)


def _sexpr(text: str):
    tokens = text.replace("(", " ( ").replace(")", " ) ").split()

    def read(i):
        if tokens[i] != "(":
            return tokens[i], i + 1
        out, i = [], i + 1
        while tokens[i] != ")":
            x, i = read(i)
            out.append(x)
        return out, i + 1
    return read(0)[0]


def _domain(case: Case, decl: str, symbols: dict) -> tuple[str, list[str]]:
    v, t = decl.split(":")
    return v, [i for i in sorted(symbols) if symbols[i] in case.subtypes(t)]


def holds(case: Case, f, b: dict, symbols: dict, links) -> bool:
    """Does condition f hold at binding b in the world (symbols, links)?"""
    op, args = f[0], f[1:]
    sub = lambda g, b2=b: holds(case, g, b2, symbols, links)  # noqa: E731
    if op == "not":
        return not sub(args[0])
    if op in ("and", "or"):
        return (all if op == "and" else any)(map(sub, args))
    if op == "when":
        return not sub(args[0]) or sub(args[1])
    if op == "forall":
        v, dom = _domain(case, args[0], symbols)
        return all(sub(args[1], {**b, v: i}) for i in dom)
    x, y = (b.get(a, a) for a in args)
    return x == y if op in ("=", "eq") else (x, y, op) in links


def _effect(case: Case, f, b: dict, ctx, symbols: dict, links: set) -> None:
    """Applies effect f to symbols and links; ctx: (the world before the rule, the symbols after the
    rewrite), where conditions are read and foralls range."""
    op, args = f[0], f[1:]
    if op == "and":
        for g in args:
            _effect(case, g, b, ctx, symbols, links)
    elif op == "when":
        if holds(case, args[0], b, *ctx[0]):
            _effect(case, args[1], b, ctx, symbols, links)
    elif op == "forall":
        v, dom = _domain(case, args[0], ctx[1])
        for i in dom:
            _effect(case, args[1], {**b, v: i}, ctx, symbols, links)
    elif op == "retype":
        symbols[b[args[0]]] = args[1]
    elif op == "not":
        links.discard((b[args[0][1]], b[args[0][2]], args[0][0]))
    else:
        links.add((b[args[0]], b[args[1]], op))


def explore(case: Case, world) -> list | None:
    """The states reachable with the active rules, breadth first; None past MAX_STATES states or
    MAX_STEPS rule applications."""
    limit = len(world[0]) + MAX_GROWTH
    key = lambda s: (tuple(sorted(s[0].items())), s[1])  # noqa: E731
    states, seen, steps = [world], {key(world)}, 0
    for symbols, links in states:
        for r in case.rules:
            for b in match(case, *r["lhs"], symbols, links) if r["active"] else ():
                if r["precondition"] and not holds(case, _sexpr(r["precondition"]), b, symbols, links):
                    continue
                s = apply(case, r, b, symbols, links)
                if len(s[0]) > limit:
                    continue
                steps += 1
                if key(s) not in seen:
                    seen.add(key(s))
                    states.append(s)
                if len(states) > MAX_STATES or steps > MAX_STEPS:
                    return None
    return states


def generate(seed: int, index: int, features: dict[str, float] | None = None) -> dict[str, str]:
    """The three files of case `index` under `seed`: {file name: text}."""
    rng = random.Random(f"agm-conformance:{seed}:{index}")
    case = Case(rng, f"case-{index:04d}", features or FEATURES)
    return {"grammar.aggl": case.grammar_text(), "world.xml": case.world_text(),
            "mission.aggt": case.mission_text()}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--count", type=int, default=600)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--without", default="", help=f"features to leave out, comma-separated: {', '.join(FEATURES)}")
    args = ap.parse_args(argv)
    features = dict(FEATURES)
    for f in filter(None, args.without.split(",")):
        if f not in features:
            ap.error(f"unknown feature {f!r}")
        features[f] = 0.0
    for i in range(args.count):
        d = args.out / f"case-{i:04d}"
        d.mkdir(parents=True, exist_ok=True)
        for name, text in generate(args.seed, i, features).items():
            (d / name).write_text(text)


if __name__ == "__main__":
    main()
