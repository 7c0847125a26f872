"""``python -m services.agents SETTINGS --name NAME``: the simulated agent."""

import sys

from agm.runtime.service import service_main
from services.agents.sim_agent import run

if __name__ == "__main__":
    sys.exit(service_main("agent", run))
