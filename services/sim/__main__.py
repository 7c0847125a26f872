"""``python -m agm_services.sim SETTINGS --name NAME``: the SAPIEN room and the robot's body."""

import logging
import sys

from agm.runtime.node import Node
from agm.runtime.service import service_main, spec_for
from agm_services.sim.service import from_settings

log = logging.getLogger("agm.sim")


def run(settings, comp, stop):
    try:
        service = from_settings(comp)
    except ValueError as e:
        log.error("%s: %s", comp["name"], e)
        return 2
    # Render before saying we are alive: the first frame takes seconds.
    log.info("sim %s: room of seed %d built, first render took %.1f s", comp["name"], service.sim.layout.seed,
             service.warm_up())
    with Node(settings.robot, spec_for(settings, comp), "sim", comp["name"], token=False) as node:
        service.serve(node, stop)


if __name__ == "__main__":
    sys.exit(service_main("sim", run))
