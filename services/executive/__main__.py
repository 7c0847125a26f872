"""``python -m agm_services.executive SETTINGS --name NAME``: the executive (service.ExecutiveService)."""

import sys

from agm.runtime.service import service_main
from agm_services.executive.service import run

if __name__ == "__main__":
    sys.exit(service_main("executive", run))
