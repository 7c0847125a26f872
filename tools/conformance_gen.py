"""Seeded random generator of small AGM cases for the conformance suite (the original AGM as oracle).

    python tools/conformance_gen.py --seed 0 --count 600 --out DIR [--without FEATURE,...]

writes DIR/case-0000/{grammar.aggl,world.xml,mission.aggt}, ... Each case is drawn from its own
generator, seeded by (seed, index), so case i is the same whatever --count is.

A case is a typed grammar (2-4 types, some with parents, sometimes one with two; 2-5 rules of 1-3
nodes a side that create, delete and retype symbols, add and remove links, with negated links, and
now and then a precondition or an effect), a world of 2-5 symbols, and a mission: a pattern over
constants (existing ids) and variables, negated links sometimes, a precondition sometimes. They are
small, so that the original planner (which lets the world grow by at most 5 symbols) solves or
exhausts them in well under a few seconds.

Only what both parsers accept is written: the original needs the `name=` header, a `types` section,
integer costs, a graph's nodes before its links and one formula per precondition/effect block.
Constructs on which the two are known to differ (see tests/conformance/constructs/) are left out by
default: RHS-only negated links, a link negated on the RHS that the LHS requires, effects over
deleted symbols, `exists`, `eq`, effect create/delete/retype and mission constants a rule could
delete (the original crashes on those). --with rhs_negation puts the first two back in.
"""

from __future__ import annotations

import argparse
import random
from pathlib import Path

TYPE_NAMES = ["ta", "tb", "tc", "td"]
LABELS = ["lk", "at", "in"]
LHS_VARS = ["a", "b", "c"]
NEW_VARS = ["n", "m"]
MISSION_VARS = ["x", "y", "z"]

# Probabilities of the optional features; --without sets some to 0, --with rhs_negation sets it > 0.
FEATURES = {
    "precondition": 0.15,   # a rule precondition
    "effect": 0.15,         # a rule effect
    "mission_precondition": 0.12,
    "create": 0.3,          # the rule creates a symbol
    "delete": 0.12,         # per LHS node: the rule deletes it
    "retype": 0.12,         # per kept node: the rule retypes it
    "lhs_negation": 0.3,    # per LHS link
    "mission_negation": 0.2,
    "passive": 0.05,
    "rhs_negation": 0.0,    # RHS-only negated links and LHS link negated on the RHS (known divergence)
}


class Case:
    """One random case; text() of each file."""

    def __init__(self, rng: random.Random, name: str, features: dict[str, float]):
        self.rng, self.name, self.p = rng, name, features
        self.types = self._types()
        self.rules = [self._rule(f"rule{i}") for i in range(rng.randint(2, 5))]
        self.world = self._world()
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
        for p in self.types[t]:
            out |= self.ancestors(p)
        return out

    def subtypes(self, t: str) -> set[str]:
        return {s for s in self.types if t in self.ancestors(s)}

    # -- rules ---------------------------------------------------------------
    def _links(self, nodes: list[str], count: int, neg: str | None, avoid=()) -> list[tuple]:
        """Up to `count` distinct random links among `nodes` (self-links rarely)."""
        rng, out, seen = self.rng, [], {l[:3] for l in avoid}
        for _ in range(count * 10):
            if len(out) == count:
                break
            s, d = rng.choice(nodes), rng.choice(nodes)
            if s == d and (len(nodes) > 1 and rng.random() < 0.7):
                continue
            link = (s, d, rng.choice(LABELS))
            if link not in seen:
                seen.add(link)
                out.append(link + (bool(neg) and self.chance(neg),))
        return out

    def _rule(self, name: str) -> dict:
        rng = self.rng
        lhs = {v: rng.choice(list(self.types)) for v in LHS_VARS[: rng.randint(1, 3)]}
        lhs_links = self._links(list(lhs), rng.randint(0, 2), "lhs_negation")
        kept = [v for v in lhs if not self.chance("delete")] or [rng.choice(list(lhs))]
        rhs = {v: lhs[v] for v in kept}
        for v in kept:
            if self.chance("retype"):
                rhs[v] = rng.choice([t for t in self.types if t != lhs[v]])
        if len(rhs) < 3 and self.chance("create"):
            rhs[NEW_VARS[0]] = rng.choice(list(self.types))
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
        created = [v for v in rhs if v not in lhs]
        if created:  # tie the new symbol to a kept one
            k = rng.choice(kept)
            ends = (created[0], k) if rng.random() < 0.5 else (k, created[0])
            rhs_links.append(ends + (rng.choice(LABELS), False))
        rhs_links += self._links(list(rhs), rng.randint(0, 2 - len(created)), "rhs_negation",
                                 lhs_links + rhs_links)
        positive = lambda links: {l for l in links if not l[3]}  # noqa: E731
        if rhs == lhs and positive(rhs_links) == positive(lhs_links):  # make the rule do something
            rhs_links += self._links(list(rhs), 1, None, lhs_links + rhs_links)
        rule = {"name": name, "cost": rng.randint(1, 5), "active": not self.chance("passive"),
                "lhs": (lhs, lhs_links), "rhs": (rhs, rhs_links), "precondition": None, "effect": None}
        if self.chance("precondition"):
            rule["precondition"] = self.condition(list(lhs), 2, allow_when=True)
        if self.chance("effect"):
            rule["effect"] = self._effect(list(lhs), kept + created)
        return rule

    # -- formulas --------------------------------------------------------------
    def atom(self, a: list[str], b: list[str] | None = None) -> str:
        return f"({self.rng.choice(LABELS)} {self.rng.choice(a)} {self.rng.choice(b or a)})"

    def condition(self, vars_: list[str], depth: int, allow_when=False, allow_or=True, quant=True) -> str:
        """A random condition over vars_: links, =, not, and, or, when (implication), forall."""
        rng = self.rng
        kinds = ["atom", "atom"] + (["eq"] if len(vars_) > 1 else [])
        if depth > 0:
            kinds += ["not", "and"] + (["or"] if allow_or else []) + (["when"] if allow_when else [])
            kinds += ["forall"] if quant else []
        k = rng.choice(kinds)
        sub = lambda: self.condition(vars_, depth - 1, allow_when, allow_or, quant)  # noqa: E731
        if k == "atom":
            return self.atom(vars_)
        if k == "eq":
            a, b = rng.sample(vars_, 2)
            return f"(= {a} {b})"
        if k == "not":
            return f"(not {sub()})"
        if k in ("and", "or"):
            return f"({k} {sub()} {sub()})"
        if k == "when":
            return f"(when {sub()} {sub()})"
        q, t = "q", rng.choice(list(self.types))
        body = self.atom(["q"], vars_) if rng.random() < 0.5 else self.atom(vars_, ["q"])
        if rng.random() < 0.5:
            body = f"(not {body})" if rng.random() < 0.5 else f"(when {self.atom(vars_)} {body})"
        return f"(forall {q}:{t} {body})"

    def _effect(self, lhs_vars: list[str], rhs_vars: list[str]) -> str:
        """Link additions and deletions over surviving symbols, conditional (when) or over a forall."""
        rng, parts = self.rng, []
        for _ in range(rng.randint(1, 2)):
            k = rng.choice(["add", "del", "when", "forall"])
            lit = self.atom(rhs_vars)
            lit = lit if k != "del" and rng.random() < 0.5 else f"(not {lit})"
            if k == "when":
                cond = self.condition([v for v in lhs_vars if v in rhs_vars] or rhs_vars, 1,
                                      allow_or=False, quant=False)
                lit = f"(when {cond} {lit})"
            elif k == "forall":
                t, lab, other = rng.choice(list(self.types)), rng.choice(LABELS), rng.choice(rhs_vars)
                cond = f"({lab} q {other})" if rng.random() < 0.5 else f"({lab} {other} q)"
                lit = rng.choice([f"(when {cond} (not {cond}))", f"({rng.choice(LABELS)} q {other})",
                                  f"(when {cond} {self.atom(['q'], rhs_vars)})"])
                lit = f"(forall q:{t} {lit})"
            parts.append(lit)
        return parts[0] if len(parts) == 1 else f"(and {' '.join(parts)})"

    # -- world and mission -----------------------------------------------------
    def _world(self) -> tuple[dict[str, str], list[tuple]]:
        rng = self.rng
        ids = [str(i) for i in range(1, rng.randint(2, 5) + 1)]
        if rng.random() < 0.2:  # a gap in the ids
            ids[-1] = str(int(ids[-1]) + rng.randint(1, 3))
        symbols = {i: rng.choice(list(self.types)) for i in ids}
        return symbols, [l[:3] for l in self._links(ids, rng.randint(0, 4), None)]

    def _mission(self) -> dict:
        rng = self.rng
        deletable = set()
        for r in self.rules:
            for v, t in r["lhs"][0].items():
                if v not in r["rhs"][0]:
                    deletable |= self.subtypes(t)
        safe = [i for i, t in self.world[0].items() if t not in deletable]
        nodes = {}
        for v in MISSION_VARS[: rng.randint(1, 3)]:
            free = [i for i in safe if i not in nodes]
            if free and rng.random() < 0.4:
                c = rng.choice(free)
                nodes[c] = rng.choice(sorted(self.ancestors(self.world[0][c])))
            else:
                nodes[v] = rng.choice(list(self.types))
        links = self._links(list(nodes), rng.randint(1, 3), "mission_negation")
        if links and all(l[3] for l in links):
            links[0] = links[0][:3] + (False,)
        pre = None
        names = [n for n in nodes if not n.isdigit()]
        if names and self.chance("mission_precondition"):
            pre = self.condition(list(nodes), 1, quant=rng.random() < 0.5)
        return {"nodes": nodes, "links": links, "precondition": pre}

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
        out += [f'\t<link src="{s}" dst="{d}" label="{label}" />' for s, d, label in links]
        return "\n".join(out + ["</AGMModel>"]) + "\n"

    def mission_text(self) -> str:
        m = self.mission
        out = ["{", self.graph_text(m["nodes"], m["links"], "\t", self.rng.random() < 0.5), "}"]
        if m["precondition"]:
            out += ["precondition", "{", f"\t{m['precondition']}", "}"]
        return "\n".join(out) + "\n"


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
    ap.add_argument("--without", default="", help=f"comma-separated features to leave out: {', '.join(FEATURES)}")
    ap.add_argument("--with", dest="with_", default="", help="comma-separated features to put in (rhs_negation)")
    args = ap.parse_args(argv)
    features = dict(FEATURES)
    for f in filter(None, args.without.split(",")):
        if f not in features:
            ap.error(f"unknown feature {f!r}")
        features[f] = 0.0
    for f in filter(None, args.with_.split(",")):
        if f not in features:
            ap.error(f"unknown feature {f!r}")
        features[f] = features[f] or 0.1
    for i in range(args.count):
        d = args.out / f"case-{i:04d}"
        d.mkdir(parents=True, exist_ok=True)
        for name, text in generate(args.seed, i, features).items():
            (d / name).write_text(text)


if __name__ == "__main__":
    main()
