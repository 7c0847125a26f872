"""A simulated agent, as the original AGM's: it "performs" the plan's first
step by applying the rule to the model itself and proposes the result.

Settings keys: ``rules`` (the rules it implements), ``grammar``, ``delay``
(seconds it pretends each action takes).
"""

import logging
import sys
import time

from agm.aggl import load_grammar
from agm.rewrite import Engine
from agm.runtime.agent import Agent, apply_step_to_model
from agm.runtime.service import service_main, spec_for

log = logging.getLogger("agm.sim_agent")


class SimAgent(Agent):
    def __init__(self, engine: Engine, delay: float, *args, **kw):
        super().__init__(*args, **kw)
        self.engine, self.delay = engine, delay

    def act(self, model, step):
        time.sleep(self.delay)
        return apply_step_to_model(self.engine, model, step)


def run(settings, comp, stop):
    engine = Engine(load_grammar(comp["grammar"]))
    rules = list(comp.get("rules", []))
    unknown = [r for r in rules if r not in engine.grammar.rules]
    if unknown:
        log.error("rules not in %s: %s", comp["grammar"], ", ".join(unknown))
        return 2
    SimAgent(engine, float(comp.get("delay", 0.0)), settings.robot, comp["name"], rules,
             spec_for(settings, comp)).run(stop)


if __name__ == "__main__":
    sys.exit(service_main("agent", run))
