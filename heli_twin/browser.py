"""Debian's Chromium, headless, driven by selenium: open a page of ``heli_twin.page`` from the file
system, read it, save a screenshot.

    python -m heli_twin.browser renders/index.html docs/report.png [--size 1280x800]

Chromium and ChromeDriver are Debian's (``/usr/bin/chromium``, ``/usr/bin/chromedriver``; ``make
setup`` installs them where apt-get is available), selenium is in the ``dev`` extra; no browser
build is ever downloaded (selenium's own driver manager is bypassed by naming the driver).
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
import sys
from pathlib import Path

from controllers.errors import BrowserError, ControlError

CHROMIUM = ("chromium", "chromium-browser")
DRIVER = "chromedriver"
INSTALL = "apt-get install -y chromium chromium-driver (make setup runs it where apt-get is available)"
ARGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
        "--autoplay-policy=no-user-gesture-required", "--allow-file-access-from-files", "--mute-audio")


def binaries() -> tuple[str, str]:
    """(chromium, chromedriver) paths; BrowserError with the line that installs them if missing."""
    browser = next((p for p in map(shutil.which, CHROMIUM) if p), None)
    driver = shutil.which(DRIVER)
    if browser is None or driver is None:
        missing = " and ".join(n for n, p in (("chromium", browser), ("chromedriver", driver)) if p is None)
        raise BrowserError(f"{missing} not found: install Debian's browser with `{INSTALL}`")
    return browser, driver


@contextlib.contextmanager
def chromium(width: int = 1280, height: int = 800):
    """A headless Chromium (a selenium WebDriver) with a ``width`` x ``height`` window; quit on exit."""
    browser, driver = binaries()
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        raise BrowserError("selenium is not installed: pip install -e '.[dev]' (make setup does)") from None
    opts = webdriver.ChromeOptions()
    opts.binary_location = browser
    for arg in (*ARGS, f"--window-size={width},{height}"):
        opts.add_argument(arg)
    drv = webdriver.Chrome(service=Service(driver), options=opts)
    try:
        drv.set_window_size(width, height)
        yield drv
    finally:
        drv.quit()


def screenshot(page: str | Path, png: str | Path, width: int = 1280, height: int = 800) -> Path:
    """Open ``page`` (a local HTML file) and save what a ``width`` x ``height`` window shows."""
    page, png = Path(page).resolve(), Path(png)
    if not page.is_file():
        raise BrowserError(f"no page at {page}: run `python -m heli_twin.run all` first")
    with chromium(width, height) as drv:
        drv.get(page.as_uri())
        # the viewport itself is width x height (the window's frame is not part of it)
        inner = drv.execute_script("return [window.innerWidth, window.innerHeight]")
        drv.set_window_size(2 * width - inner[0], 2 * height - inner[1])
        png.parent.mkdir(parents=True, exist_ok=True)
        if not drv.save_screenshot(str(png)):
            raise BrowserError(f"cannot write the screenshot to {png}")
    return png


def main(argv: list[str] | None = None) -> int:
    """The command line: a screenshot of a page."""
    ap = argparse.ArgumentParser(prog="python -m heli_twin.browser", description=__doc__.splitlines()[0])
    ap.add_argument("page", help="an index.html that `all` or a campaign wrote")
    ap.add_argument("png", help="where the screenshot goes")
    ap.add_argument("--size", default="1280x800", help="viewport WIDTHxHEIGHT (default 1280x800)")
    args = ap.parse_args(argv)
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
        print(screenshot(args.page, args.png, width, height))
    except ValueError:
        print(f"error: --size must be WIDTHxHEIGHT, got {args.size!r}", file=sys.stderr)
        return 2
    except ControlError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
