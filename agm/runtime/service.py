"""What every service process shares: ``python -m agm_services.<role> SETTINGS --name NAME``,
log lines that name the component, and a clean stop on SIGTERM / SIGINT."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from collections.abc import Callable
from types import FrameType
from typing import Any

from .config import component_spec
from .settings import Settings, SettingsError, load_settings


def spec_for(settings: Settings, comp: dict[str, Any]) -> dict[str, Any]:
    sec = settings.security(comp.get("zenoh_user", comp["name"]), comp["role"])
    return component_spec(settings.endpoint, comp["role"], comp.get("mode", settings.mode), settings.listen, sec)


class _Stop(threading.Event):
    """The stop event of a service's main thread.  An untimed wait polls: a signal
    may be delivered to one of zenoh's threads, and Python runs its handler only
    when the main thread next runs bytecode, which a thread blocked on a lock
    forever never does (Ctrl-C on `agm up` left components hanging)."""

    def wait(self, timeout: float | None = None) -> bool:
        if timeout is not None:
            return super().wait(timeout)
        while not super().wait(0.2):
            pass
        return True


def service_main(role: str, run: Callable[[Settings, dict[str, Any], threading.Event], int | None],
                 argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=f"agm_services.{role}")
    ap.add_argument("settings", help="the stack's settings file (configs/*.toml)")
    ap.add_argument("--name", required=True, help="this component's name in the settings file")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr,
                        format=f"%(asctime)s {args.name} %(levelname)s %(message)s")
    log = logging.getLogger(f"agm.{role}")
    try:
        settings = load_settings(args.settings)
        comp = settings.component(args.name)
    except SettingsError as e:
        log.error("%s", e)
        return 2
    if comp["role"] != role:
        log.error("component %s has role %s, not %s", args.name, comp["role"], role)
        return 2
    stop = _Stop()

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        log.info("stopping (%s)", signal.Signals(signum).name)
        # Not stop.set() here: the handler runs in the main thread, which may be inside
        # stop.wait() holding the Event's (non-reentrant) lock, and would deadlock on it.
        threading.Thread(target=stop.set, name="stop", daemon=True).start()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    return run(settings, comp, stop) or 0
