import os
from pathlib import Path

import harness
import pytest
from harness import GRAMMARS, ROOT

from agm import load_grammar, load_mission, load_world, parse_grammar

CORPUS = Path(os.environ.get("AGM_CORPUS", ROOT.parent / "shared" / "agm-corpus"))


@pytest.fixture(scope="session")
def mug():
    """The paper's grammar, initial world and mission."""
    return (load_grammar(GRAMMARS / "mug.aggl"), load_world(GRAMMARS / "mug-world.xml"),
            load_mission(GRAMMARS / "mug-mission.aggt"))


def rooms(k: int):
    """k unmodelled rooms in a row joined by doors (grammars/mug-rooms.aggl), and the mission
    text: model them all, a mug on a table in the last (benchmarks/scenarios.py's rooms-k)."""
    from agm.model import model_from_structure
    w = model_from_structure({1: "robot", **{2 + i: "floor" for i in range(k)}},
                             [(1, 2, "in"), *((2 + i, 3 + i, "door") for i in range(k - 1))])
    body = " ".join(f"{2 + i}:room" for i in range(k))
    return w, f"{{ 1:robot {body} t:table m:mug m->t(in) t->{k + 1}(in) }}"


def rooms_case(k: int, every: bool = False):
    """(grammar, world, mission) of rooms-k, or with ``every``, a mug on a table in every
    room (benchmarks/scenarios.py's every-room-k)."""
    from agm import parse_mission
    w, text = rooms(k)
    if every:
        body = " ".join(f"{2 + i}:room t{i}:table m{i}:mug t{i}->{2 + i}(in) m{i}->t{i}(in)" for i in range(k))
        text = f"{{ 1:robot {body} }}"
    return load_grammar(GRAMMARS / "mug-rooms.aggl"), w, parse_mission(text, "rooms")


def tables_case(n: int):
    """(grammar, world, mission): the paper's room with n tables in it, each holding a mug
    (benchmarks/scenarios.py's tables-n)."""
    from agm import parse_mission
    body = " ".join(f"t{i}:table m{i}:mug t{i}->2(in) m{i}->t{i}(in)" for i in range(n))
    return (load_grammar(GRAMMARS / "mug.aggl"), load_world(GRAMMARS / "mug-world.xml"),
            parse_mission(f"{{ 1:robot 2:room 1->2(in) {body} }}", f"tables-{n}"))


def grammar(body: str, types: str | None = None):
    """A grammar from rule text, optionally with a types{} section."""
    head = "name=test\n===\n"
    if types is not None:
        head += "types\n{\n" + types + "\n}\n===\n"
    return parse_grammar(head + body)


def needs_corpus():
    return pytest.mark.skipif(not CORPUS.is_dir(), reason=f"AGM corpus not found at {CORPUS}")


# -- stacks (tests/harness.py): their logs in a failing test's report, nothing left running ----------

@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if rep.failed:
        for name, log in harness.open_stack_logs():
            rep.sections.append((f"stack log: {name} (last 6000 characters)", log))


@pytest.hookimpl(tryfirst=True)            # before -m deselects
def pytest_collection_modifyitems(config, items):
    # whatever needs a container engine is slow too: the default set (-m "not slow") leaves it out
    for item in items:
        if item.get_closest_marker("docker"):
            item.add_marker(pytest.mark.slow)


def pytest_sessionfinish(session, exitstatus):
    left = harness.kill_leftovers()
    tr = session.config.pluginmanager.get_plugin("terminalreporter")
    if left and tr is not None:
        tr.write_line(f"harness: {len(left)} process group(s) were left running, now killed: {left}", red=True)
