"""The live view service: a web page of the model, the plan, the events and
who is alive (agm_services.webview.view).  It only reads the wire.

Settings: ``host`` (default 127.0.0.1) and ``port`` (default 8080; 0 picks a
free one), overridden by ``AGM_WEBVIEW_HOST`` / ``AGM_WEBVIEW_PORT`` (in a
container the page must listen on every interface).
"""

import logging
import os
import sys

from agm.runtime.node import Node
from agm.runtime.service import service_main, spec_for
from agm_services.webview.view import LiveView, serve

log = logging.getLogger("agm.webview")


def run(settings, comp, stop):
    host = os.environ.get("AGM_WEBVIEW_HOST") or comp.get("host", "127.0.0.1")
    port = int(os.environ.get("AGM_WEBVIEW_PORT") or comp.get("port", 8080))
    with Node(settings.robot, spec_for(settings, comp), "webview", comp["name"]) as node:
        view = LiveView(node)
        try:
            server = serve(view, host, port)
        except OSError as e:
            log.error("cannot listen on %s:%d: %s", host, port, e.strerror)
            return 2
        h, p = server.server_address[:2]
        log.info("webview %s: http://%s:%d/ (robot %s)", comp["name"], h, p, settings.robot)
        stop.wait()
        view.stop()
        server.shutdown()
        server.server_close()


if __name__ == "__main__":
    sys.exit(service_main("webview", run))
