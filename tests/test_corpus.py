"""The original AGM corpus: every grammar loads or is refused for its
documented reason; reference plans replay; missions are solved."""

import sys

import pytest
from conftest import CORPUS, ROOT, needs_corpus

from agm import GrammarError, load_grammar

sys.path.insert(0, str(ROOT / "tools"))
import corpus as C

pytestmark = [needs_corpus(), pytest.mark.corpus]

GRAMMARS = sorted(p.relative_to(CORPUS).as_posix() for p in CORPUS.rglob("*.aggl")) if CORPUS.is_dir() else []


def test_corpus_has_27_grammars():
    assert len(GRAMMARS) == 27


@pytest.mark.parametrize("path", GRAMMARS)
def test_grammar_loads_or_is_refused_for_its_documented_reason(path):
    if path in C.REFUSED:
        with pytest.raises(GrammarError) as e:
            load_grammar(CORPUS / path)
        assert C.REFUSED[path] in str(e.value)
        assert str(CORPUS / path).split("/")[-1] in str(e.value)  # the error names a file
    else:
        g = load_grammar(CORPUS / path)
        assert g.rules


def test_egg_loads_with_the_include_directory():
    g = load_grammar(CORPUS / "examples/egg/grammar.aggl", [str(CORPUS / "examples/workingCopy/egg")])
    assert "freirJerarquico" in g.rules and g.rules["freirJerarquico"].hierarchical


# Missions the native planner solves in well under a few seconds each here;
# `make corpus` runs them all and writes docs/corpus.md.
QUICK = [c for c in C.CASES if c.mission.endswith((
    "clean_table_easy/target0.xml", "clean_table_easy/target1.xml", "clean_table_easy/target2.xml",
    "clean_table_easy/target3.xml", "basic/targetModel.aggt", "ejemploSencillo_2/AGGL/objetivo.xml",
    "logisticsTyped/goal0.xml", "logisticsTyped/goal1.xml", "logistics/goal0.xml",
    "makeMeCoffee/navigation/oneStep/target.xml", "perception/findGranny/target.xml",
    "navigation/hallToPatio/target.xml"))]

EXPECTED_COST = {
    "clean_table_easy/target0.xml": 1, "clean_table_easy/target1.xml": 3, "clean_table_easy/target2.xml": 3,
    "clean_table_easy/target3.xml": 6, "basic/targetModel.aggt": 230, "logisticsTyped/goal0.xml": 4,
    "logisticsTyped/goal1.xml": 3, "logistics/goal0.xml": 4,
}


@pytest.mark.parametrize("case", QUICK, ids=lambda c: f"{c.grammar.split('/')[-2]}-{c.mission.split('/')[-1]}")
def test_quick_missions_are_solved(case):
    row = C.run_case(CORPUS, case, time_limit=30)
    assert row.status == "solved", row.note
    for suffix, cost in EXPECTED_COST.items():
        if case.mission.endswith(suffix):
            assert row.cost == cost
    if case.plan:
        assert "reaches the mission" in row.reference, row.reference
        # Our optimal plan is never longer than the original's reference plan.
        assert row.length <= int(row.reference.split()[0])


def test_clean_table_hard_reference_plan_needs_a_rule_the_grammar_lacks():
    case = next(c for c in C.CASES if "clean_table_hard/" in c.grammar)
    row = C.run_case(CORPUS, case, time_limit=10)
    assert row.status == "unsolvable"
    assert "uses unknown rule setTableClean" in row.reference
