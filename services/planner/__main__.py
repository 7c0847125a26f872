"""``python -m agm_services.planner SETTINGS --name NAME``: the planner service (service.PlannerService)."""

import sys

from agm.runtime.service import service_main
from agm_services.planner.service import run

if __name__ == "__main__":
    sys.exit(service_main("planner", run))
