"""The compiled preconditions and effects agree with a plain interpreter.

agm/matching.py compiles formulas (closures, generated matcher code, an
indexed ``forall``) and agm/rewrite.py applies rules incrementally;
tests/formula_oracle.py reads the same formulas and rewrites states the plain
way.  Over every grammar at hand with a precondition or an effect -- the
random conformance cases (tools/conformance_gen.py, seed 0, 200 cases), the
construct cases (tests/conformance/constructs/), the project's grammars
(grammars/) and, when it is there, the AGM corpus -- and over the states a
few rule applications reach from their worlds, and from their worlds with
each such rule's LHS planted in (plus a few random links), every candidate
match (the LHS matched without the precondition) must pass the compiled
precondition exactly when the oracle says it holds, and every application
must give the oracle's successor: the same types, links and binding (and a
key and link index equal to those the successor would compute from scratch).
Effects are checked under each ``effect_order`` x ``effect_domain`` reading.
"""

from __future__ import annotations

import dataclasses
import json
import os
import random
import sys
from pathlib import Path

import formula_oracle as oracle
import pytest

from agm import formula as F
from agm.aggl import GrammarError, load_grammar, load_mission, parse_grammar, parse_mission
from agm.grammar import Rule, Semantics
from agm.matching import Matcher
from agm.model import ModelError
from agm.problem import align_types
from agm.rewrite import Engine
from agm.state import State
from agm.worldio import load_world, world_from_xml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))
import conformance_gen  # tools/ is not a package: imported once it is on the path

CORPUS = Path(os.environ.get("AGM_CORPUS", ROOT.parent / "shared" / "agm-corpus"))
RANDOM_SEED, RANDOM_COUNT = 0, 200
DEPTH = 3             # rule applications from the world
MAX_STATES = 40       # states reached from the world (and again from the planted states)
CORPUS_MAX_STATES = 10  # the corpus's worlds are bigger
PLANTED_VARIANTS = 3  # per rule with a formula: its LHS planted in the world, then with random links
MISSION = "<mission>"
READINGS = [Semantics(effect_order=o, effect_domain=d)
            for o in ("sequence", "deletes_first") for d in ("after", "before")]


def _has_formulas(g, mission=None) -> bool:
    return any(r.precondition is not None or r.effect is not None for r in g.plain_rules) or (
        mission is not None and mission.precondition is not None)


def _cases():
    """(name, grammar, world, mission or None) for every grammar with a
    precondition or an effect, or whose mission has a precondition."""
    out = []
    for i in range(RANDOM_COUNT):
        files = conformance_gen.generate(RANDOM_SEED, i)
        name = f"random-{RANDOM_SEED}-{i:04d}"
        g = parse_grammar(files["grammar.aggl"], name)
        m = parse_mission(files["mission.aggt"], name)
        if _has_formulas(g, m):
            out.append((name, g, world_from_xml(files["world.xml"], name), m))
    paths = [(d / "grammar.aggl", d / "world.xml", d / "mission.aggt")
             for d in sorted((ROOT / "tests" / "conformance" / "constructs").iterdir()) if d.is_dir()]
    paths += [(p, p.with_name(p.stem + "-world.xml"), p.with_name(p.stem + "-mission.aggt"))
              for p in sorted((ROOT / "grammars").rglob("*.aggl"))]
    for gp, wp, mp in paths:
        if not gp.is_file() or not wp.is_file():
            continue
        try:
            g = load_grammar(gp)
            w = load_world(wp)
            m = load_mission(mp) if mp.is_file() else None
        except (GrammarError, ModelError):
            continue  # constructs the project refuses at load time
        if _has_formulas(g, m):
            align_types(g, w, m)
            out.append((str(gp.relative_to(ROOT)), g, w, m))
    return out


CASES = _cases()


def _reachable(engine: Engine, starts: list[State], depth: int, cap: int) -> list[State]:
    """``starts`` and the states within ``depth`` applications of any rule
    (passive ones too), breadth first, ``cap`` at most."""
    states, seen = [], set()
    for st in starts:
        if st.key() not in seen:
            seen.add(st.key())
            states.append(st)
    frontier = list(states)
    for _ in range(depth):
        nxt = []
        for st in frontier:
            for _, succ, _ in engine.successors(st, active_only=False):
                k = succ.key()
                if k not in seen and len(states) < cap:
                    seen.add(k)
                    states.append(succ)
                    nxt.append(succ)
        frontier = nxt
    return states


def _planted(g, world: State, rules: list[Rule], rng: random.Random) -> list[State]:
    """For each rule, the world with a copy of the rule's LHS added (so that
    it matches, whatever the world), then copies with a few random links
    more (so that its precondition and effect conditions vary)."""
    labels = sorted({l.label for r in g.plain_rules for p in (r.lhs, r.rhs) for l in p.links}
                    | {a.label for r in rules for f in (r.precondition, r.effect) if f is not None
                       for a, _ in F.link_atoms(f)})
    out = []
    for r in rules:
        types, links, nid = dict(world.types), set(world.links), world.next_id
        ids = {}
        for n, node in r.lhs.nodes.items():
            ids[n] = nid
            types[nid] = node.type
            nid += 1
        links |= {(ids[l.src], ids[l.dst], l.label) for l in r.lhs.positive}
        symbols = sorted(types)
        for extra in range(PLANTED_VARIANTS):
            more = {(rng.choice(symbols), rng.choice(symbols), rng.choice(labels))
                    for _ in range(rng.randint(1, 4) if extra else 0)}
            out.append(State(types, frozenset(links | more), nid, nid))
    return out


def _reading(g, sem: Semantics):
    """``g`` with every rule read under ``sem``'s effect_order and effect_domain."""
    rules = {}
    for name, r in g.rules.items():
        if isinstance(r, Rule):
            s = dataclasses.replace(r.semantics, effect_order=sem.effect_order, effect_domain=sem.effect_domain)
            r = dataclasses.replace(r, semantics=s)
        rules[name] = r
    return dataclasses.replace(g, rules=rules)


def _canonical(b: dict) -> tuple:
    return tuple(sorted(b.items()))


def check_grammar(name: str, g, world, mission=None, max_states: int = MAX_STATES) -> dict[str, tuple[int, int]]:
    """Compare compiled code and oracle over the reachable states; per rule
    with a formula (and ``MISSION`` for the mission's precondition), how many
    (candidate matches, applications or matches that held) were compared."""
    start = State.from_model(world)
    formula_rules = [r for r in g.plain_rules if r.precondition is not None or r.effect is not None]
    engine = Engine(g)
    states = _reachable(engine, [start], DEPTH, max_states)
    states += _reachable(engine, _planted(g, start, formula_rules, random.Random(name)), 1, max_states)
    readings = [g] + [_reading(g, sem) for sem in READINGS if any(
        r.effect is not None and (r.semantics.effect_order, r.semantics.effect_domain)
        != (sem.effect_order, sem.effect_domain) for r in formula_rules)]
    counts = {r.name: (0, 0) for r in formula_rules}
    for variant in readings:
        eng = Engine(variant)
        for rule in formula_rules:
            cr = eng.compiled[rule.name]
            rule = cr.rule
            plain = Matcher(rule.lhs, variant.types)  # the LHS alone: the candidate bindings
            for st in states:
                got = {_canonical(m) for m in cr.matches(st)}
                for m in plain.matches(st):
                    want = oracle.precondition_holds(rule, variant.types, st, m)
                    assert (_canonical(m) in got) == want, (
                        f"{name}: rule {rule.name} at {m} in {sorted(st.links)}: precondition "
                        f"{F.to_text(rule.precondition)} is {want} for the oracle, not for the matcher")
                    c, a = counts[rule.name]
                    counts[rule.name] = (c + 1, a + want)
                    if not want:
                        continue
                    nxt, b = cr.apply(st, m)
                    types, links, ob = oracle.apply_rule(rule, variant.types, st, m)
                    where = f"{name}: rule {rule.name} ({rule.semantics}) at {m} in {sorted(st.links)}"
                    assert b == ob, where
                    assert nxt.types == types, (where, nxt.types, types)
                    assert nxt.links == links, (where, sorted(nxt.links ^ links))
                    if variant is g:
                        # What the new state carried over from its parent (the
                        # links touching created symbols, the link index) is
                        # what it would compute itself.
                        fresh = State(types, links, nxt.next_id, nxt.base, nxt.activated)
                        assert nxt.key() == fresh.key(), where
                        assert nxt.out == fresh.out and nxt.inc == fresh.inc, where
    if mission is not None and mission.precondition is not None:
        consts = mission.constants
        goal = Matcher(mission.pattern, g.types, frozenset(consts), mission.precondition)
        plain = Matcher(mission.pattern, g.types, frozenset(consts))
        c = a = 0
        for st in states:
            got = {_canonical(m) for m in goal.matches(st, consts)}
            for m in plain.matches(st, consts):
                want = oracle.holds(mission.precondition, st.types, st.links, m, g.types)
                assert (_canonical(m) in got) == want, (
                    f"{name}: mission at {m} in {sorted(st.links)}: precondition "
                    f"{F.to_text(mission.precondition)} is {want} for the oracle, not for the matcher")
                c, a = c + 1, a + want
        counts[MISSION] = (c, a)
    return counts


_CHECKED: dict[str, dict] = {}


def _checked(case) -> dict[str, tuple[int, int]]:
    name = case[0]
    if name not in _CHECKED:
        _CHECKED[name] = check_grammar(*case)
    return _CHECKED[name]


def _subformulas(f):
    yield f
    for child in (getattr(f, "args", ()) or ()) + tuple(
            getattr(f, a) for a in ("arg", "body", "cond", "effect") if hasattr(f, a)):
        yield from _subformulas(child)


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_compiled_formulas_agree_with_the_oracle(case):
    _checked(case)


def test_the_comparisons_exercise_every_construct():
    """Enough grammars, and every kind of formula: in preconditions that held
    and that failed, in effects that were applied."""
    names = [c[0] for c in CASES]
    assert sum(n.startswith("random-") for n in names) >= 20
    assert sum("constructs" in n for n in names) >= 20
    pre_kinds, eff_kinds, pre_outcomes, mission_outcomes = set(), set(), set(), set()
    total = missions = 0
    for case in CASES:
        g = case[1]
        for rule_name, (cands, applied) in _checked(case).items():
            total += cands + applied
            if rule_name == MISSION:
                missions += cands > 0
                mission_outcomes |= {applied > 0, applied < cands} if cands else set()
                continue
            r = g.rules[rule_name]
            if r.precondition is not None and cands:
                pre_kinds |= {type(f).__name__ for f in _subformulas(r.precondition)}
                pre_outcomes |= {applied > 0, applied < cands}
            if r.effect is not None and applied:
                eff_kinds |= {type(f).__name__ for f in _subformulas(r.effect)}
    assert total > 1000, total
    assert pre_outcomes == mission_outcomes == {True, False}
    assert missions >= 10, missions
    assert {"LinkAtom", "Not", "And", "Or", "Forall", "Exists", "When", "Eq"} <= pre_kinds, pre_kinds
    assert {"LinkAtom", "Not", "And", "Forall", "When", "Retype"} <= eff_kinds, eff_kinds


def _corpus_grammars() -> list[dict]:
    """The corpus's grammars, each once, with a world it is planned in (tests/conformance/original.json)."""
    records = json.loads((ROOT / "tests" / "conformance" / "original.json").read_text())["corpus"]
    out: dict[str, dict] = {}
    for c in records:
        out.setdefault(c["grammar"], c)
    return list(out.values())


@pytest.mark.corpus
@pytest.mark.parametrize("record", _corpus_grammars(), ids=lambda c: c["grammar"])
def test_the_corpus_formulas_agree_with_the_oracle(record):
    if not CORPUS.is_dir():
        pytest.skip(f"the corpus is not at {CORPUS}")
    try:
        g = load_grammar(CORPUS / record["grammar"], [str(CORPUS / i) for i in record.get("include", [])])
        w = load_world(CORPUS / record["world"])
    except (GrammarError, ModelError):
        pytest.skip("the grammar or world does not load")
    if not _has_formulas(g):
        pytest.skip("no precondition or effect")
    align_types(g, w, None)
    check_grammar(record["grammar"], g, w, None, CORPUS_MAX_STATES)


# -- the oracle's own reading, on small cases whose answer is known ---------------------------------

def _one_rule(effect: str, header: str = "") -> tuple:
    text = (f"name=t\n{header}===\ntypes\n{{\n(ta)\n(tb)\n}}\n===\n"
            "r : active(1)\n{\n\t{\n\t\ta:ta(0,0)\n\t\tb:tb(0,0)\n\t}\n\t=>\n\t{\n\t\ta:ta(0,0)\n"
            f"\t\tb:tb(0,0)\n\t}}\n\teffect\n\t{{\n\t\t{effect}\n\t}}\n}}\n")
    g = parse_grammar(text)
    st = State({1: "ta", 2: "tb", 3: "tb"}, frozenset({(1, 3, "on")}), 4, 4)
    return g, st


@pytest.mark.parametrize("header, want", [("", set()), ("effect_order = deletes_first\n", {(1, 2, "on")})])
def test_the_oracle_applies_effect_literals_in_the_order_chosen(header, want):
    g, st = _one_rule("(and (on a b) (not (on a b)))", header)
    r = g.rules["r"]
    types, links, _ = oracle.apply_rule(r, g.types, st, {"a": 1, "b": 2})
    assert links - {(1, 3, "on")} == want
    nxt, _ = Engine(g).compiled["r"].apply(st, {"a": 1, "b": 2})
    assert nxt.links == links


def test_the_oracle_reads_conditions_before_the_rule():
    g, st = _one_rule("(forall q:tb (when (on a q) (and (not (on a q)) (at a q))))")
    types, links, _ = oracle.apply_rule(g.rules["r"], g.types, st, {"a": 1, "b": 2})
    assert links == {(1, 3, "at")}
    assert oracle.holds(F.Exists((("q", "tb"),), F.LinkAtom("on", "a", "q")), st.types, st.links, {"a": 1}, g.types)
    assert not oracle.holds(F.Forall((("q", "tb"),), F.LinkAtom("on", "a", "q")), st.types, st.links, {"a": 1},
                            g.types)
