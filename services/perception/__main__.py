"""``python -m agm_services.perception SETTINGS --name NAME``: floor, walls, tables, objects and
obstacles from the body's depth frames (agm_services.perception.service)."""

import logging
import sys

from agm.runtime.node import Node
from agm.runtime.service import service_main, spec_for
from agm_services.perception.service import from_settings

log = logging.getLogger("agm.perception")


def run(settings, comp, stop):
    service = from_settings(comp)
    log.info("perception %s: warm-up took %.1f s", comp["name"], service.warm_up())
    with Node(settings.robot, spec_for(settings, comp), "perception", comp["name"], token=False) as node:
        log.info("perception %s serving %s", comp["name"], node.keys.perception_scan)
        service.serve(node, stop)


if __name__ == "__main__":
    sys.exit(service_main("perception", run))
