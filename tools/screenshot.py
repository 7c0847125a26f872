"""Screenshot the live view of a running stack (it starts no component itself).

    python tools/screenshot.py configs/mug-simagents.toml docs/img/live-view.png [--after-version 9]

Opens the webview component's page in headless Chromium (Debian's chromium
and chromium-driver, through selenium), waits until it shows a model (at
least version N with ``--after-version N``) and saves the picture.  The
page's address comes from the settings file (``host``, ``port``), or from
``AGM_WEBVIEW_HOST`` / ``AGM_WEBVIEW_PORT`` as for the service, or ``--url``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agm.runtime.settings import SettingsError, load_settings

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def page_url(settings_path: str, component: str | None) -> str:
    st = load_settings(settings_path)
    views = [c for c in st.components if c["role"] == "webview" and component in (None, c["name"])]
    if not views:
        raise SettingsError(f"{st.path}: no webview component" + (f" named {component!r}" if component else ""))
    c = views[0]
    host = os.environ.get("AGM_WEBVIEW_HOST") or c.get("host", "127.0.0.1")
    port = int(os.environ.get("AGM_WEBVIEW_PORT") or c.get("port", 8080))
    return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{port}/"


def browser(width: int, height: int):
    from selenium import webdriver

    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium") or "/usr/bin/chromium"
    for a in FLAGS + [f"--window-size={width},{height}", f"--user-data-dir={tempfile.mkdtemp(prefix='agm-shot-')}"]:
        opts.add_argument(a)
    service = webdriver.ChromeService(executable_path=shutil.which("chromedriver") or "/usr/bin/chromedriver")
    return webdriver.Chrome(service=service, options=opts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", help="the running stack's settings file")
    ap.add_argument("out", help="the PNG to write")
    ap.add_argument("--after-version", type=int, default=0, metavar="N", help="wait for model version N or later")
    ap.add_argument("--component", help="the webview component's name (default: the first)")
    ap.add_argument("--url", help="the page's address (instead of reading it from the settings)")
    ap.add_argument("--size", default="1400x1000", help="window size, WIDTHxHEIGHT (default 1400x1000)")
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds to wait (default 60)")
    args = ap.parse_args(argv)
    try:
        url = args.url or page_url(args.config, args.component)
        width, height = (int(x) for x in args.size.lower().split("x"))
    except (SettingsError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    d = browser(width, height)
    try:
        d.set_page_load_timeout(args.timeout)
        end = time.monotonic() + args.timeout
        while True:  # the stack may still be starting
            try:
                d.get(url)
                break
            except Exception as e:  # noqa: BLE001 - selenium's errors name the cause
                if time.monotonic() > end:
                    print(f"error: cannot open {url}: {str(e).splitlines()[0]}", file=sys.stderr)
                    return 1
                time.sleep(0.5)
        version = None
        while time.monotonic() < end:
            version = d.execute_script("return document.body.dataset.version")
            # the picture drawn is of the model shown
            drawn = d.execute_script("return !!document.querySelector('#graph svg') && "
                                     "document.querySelector('#graph').dataset.seq === document.body.dataset.modelSeq")
            if version and int(version) >= args.after_version and drawn:
                break
            time.sleep(0.1)
        else:
            print(f"error: {url} showed model {version or 'none'} within {args.timeout:g} s, "
                  f"not v{args.after_version}", file=sys.stderr)
            return 1
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        d.save_screenshot(str(out))
        print(f"wrote {out} (model v{version}, {url})")
        return 0
    finally:
        d.quit()


if __name__ == "__main__":
    sys.exit(main())
