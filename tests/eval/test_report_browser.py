"""The HTML report as a person sees it: the main job's commands (nbv.run, eval.report) in miniature,
the page opened in headless Chromium (Debian's chromium and chromium-driver, driven by selenium;
no browser is downloaded). Skipped, saying why, only where no Chromium is installed."""
import io
import json
import shutil
import time

import numpy as np
import pytest
from conftest import RUN, run_module

CHROMIUM, DRIVER = shutil.which("chromium") or shutil.which("chromium-browser"), shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(CHROMIUM is None or DRIVER is None,
                                reason="no Chromium here: apt-get install chromium chromium-driver (scripts/setup.sh "
                                       "does on Debian)")


@pytest.fixture(scope="module")
def report(small_dataset, tiny_checkpoint, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "run"
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN,
                   "--policies", "candidate,gradient,random,oracle", "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    r = run_module("eval.report", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    return out / "report.html"


@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service
    options = Options()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--enable-unsafe-swiftshader",
                 "--use-angle=swiftshader", "--window-size=1200,1000"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"performance": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    yield driver
    driver.quit()


def _image(png: bytes) -> np.ndarray:
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)


def test_the_3d_panel_renders_steps_and_loads_nothing_from_the_network(report, browser):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    assert report.stat().st_size < 15e6
    browser.get(report.resolve().as_uri())
    for _ in range(100):
        if browser.execute_script("return !!document.querySelector('#episode3d canvas')"):
            break
        time.sleep(0.1)
    assert browser.execute_script("return document.querySelectorAll('#episode3d canvas').length") >= 1
    assert browser.execute_script("const c = document.querySelector('#episode3d canvas');"
                                  "return !!(c.getContext('webgl') || c.getContext('webgl2'));") is True   # a WebGL canvas
    panel = browser.find_element(By.ID, "episode3d")
    browser.execute_script("arguments[0].scrollIntoView()", panel)
    time.sleep(0.5)
    first = _image(panel.screenshot_as_png)
    assert first.std() > 10 and len(np.unique(first.reshape(-1, 3), axis=0)) > 50      # not blank

    def visible():
        return browser.execute_script("return document.getElementById('episode3d').data.map(t => t.visible === true)")

    names = browser.execute_script("return document.getElementById('episode3d').data.map(t => t.name)")
    before = visible()
    shown = [n for n, v in zip(names, before, strict=True) if v and n.startswith("reconstruction")]
    rail = browser.find_element(By.CSS_SELECTOR, "#episode3d .slider-rail-touch-rect")
    ActionChains(browser).move_to_element_with_offset(rail, -rail.size["width"] // 2 + 12, 0).click().perform()
    time.sleep(1.0)
    after = visible()
    now = [n for n, v in zip(names, after, strict=True) if v and n.startswith("reconstruction")]
    assert shown == ["reconstruction, 3: IoU " + shown[0].split("IoU ")[1]] and now[0].startswith("reconstruction, 1:")
    assert np.abs(_image(panel.screenshot_as_png) - first).mean() > 0.5                  # what is shown changed
    requests = [json.loads(e["message"])["message"] for e in browser.get_log("performance")]
    urls = [m["params"]["request"]["url"] for m in requests if m["method"] == "Network.requestWillBeSent"]
    assert urls and all(u.startswith(("file:", "data:", "blob:")) for u in urls), urls
