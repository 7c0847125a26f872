"""The stack's Zenoh router: a Python session in router mode (there is no
zenohd here), admin space readable, listening on the settings' endpoint
(tcp/127.0.0.1:7447 by default)."""

import logging
import sys

from agm.runtime.node import Node
from agm.runtime.service import service_main, spec_for

log = logging.getLogger("agm.router")


def run(settings, comp, stop):
    spec = spec_for(settings, comp)
    with Node(settings.robot, spec, "router", comp["name"]):
        log.info("router listening on %s (admin space readable)", ", ".join(spec["listen"]))
        stop.wait()


if __name__ == "__main__":
    sys.exit(service_main("router", run))
