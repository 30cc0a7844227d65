"""Headless Chromium for the browser tests: Debian's chromium and chromium-driver
packages (scripts/ci_viewer_deps.sh installs them), driven by Selenium; no browser is
downloaded. ``chrome()`` skips the test, saying why, where either is missing."""

from __future__ import annotations

import os
import shutil

import pytest

BROWSERS = ("chromium", "chromium-browser", "google-chrome")
WINDOW = (1100, 900)


def _find(names) -> str | None:
    return next((p for p in map(shutil.which, names) if p), None)


def chrome():
    """A headless Chromium WebDriver (the caller quits it), or pytest.skip."""
    webdriver = pytest.importorskip(
        "selenium.webdriver", reason="selenium not installed (pip install softbody[notebook])"
    )
    binary = os.environ.get("SOFTBODY_CHROMIUM") or _find(BROWSERS)
    driver_path = os.environ.get("SOFTBODY_CHROMEDRIVER") or _find(("chromedriver",))
    if not (binary and os.path.exists(binary) and driver_path and os.path.exists(driver_path)):
        pytest.skip(
            "no headless browser: install Debian's chromium and chromium-driver "
            "(sudo scripts/ci_viewer_deps.sh), or set SOFTBODY_CHROMIUM/SOFTBODY_CHROMEDRIVER"
        )
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    for flag in (
        "--headless=new",
        "--no-sandbox",  # CI runs as root
        "--disable-dev-shm-usage",
        "--enable-unsafe-swiftshader",  # WebGL on the CPU where there is no GPU
        "--use-angle=swiftshader",
        f"--window-size={WINDOW[0]},{WINDOW[1]}",
        "--force-device-scale-factor=1",
    ):
        options.add_argument(flag)
    service = webdriver.ChromeService(executable_path=driver_path)
    return webdriver.Chrome(options=options, service=service)


# JavaScript: how many of the canvas's pixels differ from the background colour, and a
# coarse fingerprint of where they are (16x16 cells' counts), read back from the page.
CANVAS_PIXELS_JS = """
const host = arguments[0];
const canvases = host.querySelectorAll('canvas');
const w = canvases[0].width, h = canvases[0].height;
const c = document.createElement('canvas'); c.width = w; c.height = h;
const ctx = c.getContext('2d');
for (const k of canvases) ctx.drawImage(k, 0, 0);
const d = ctx.getImageData(0, 0, w, h).data;
const bg = [d[0], d[1], d[2]];
let lit = 0; const cells = new Array(256).fill(0);
for (let y = 0; y < h; y++) for (let x = 0; x < w; x++) {
  const i = 4 * (y * w + x);
  if (Math.abs(d[i] - bg[0]) + Math.abs(d[i + 1] - bg[1]) + Math.abs(d[i + 2] - bg[2]) > 60) {
    lit++; cells[Math.floor(16 * y / h) * 16 + Math.floor(16 * x / w)]++;
  }
}
return {lit: lit, total: w * h, cells: cells, bg: bg};
"""
