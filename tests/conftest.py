import os
from pathlib import Path

import pytest

from agm import load_grammar, load_mission, load_world, parse_grammar

ROOT = Path(__file__).resolve().parent.parent
GRAMMARS = ROOT / "grammars"
CORPUS = Path(os.environ.get("AGM_CORPUS", ROOT.parent / "shared" / "agm-corpus"))


@pytest.fixture(scope="session")
def mug():
    """The paper's grammar, initial world and mission."""
    return (load_grammar(GRAMMARS / "mug.aggl"), load_world(GRAMMARS / "mug-world.xml"),
            load_mission(GRAMMARS / "mug-mission.aggt"))


def grammar(body: str, types: str | None = None):
    """A grammar from rule text, optionally with a types{} section."""
    head = "name=test\n===\n"
    if types is not None:
        head += "types\n{\n" + types + "\n}\n===\n"
    return parse_grammar(head + body)


def needs_corpus():
    return pytest.mark.skipif(not CORPUS.is_dir(), reason=f"AGM corpus not found at {CORPUS}")
