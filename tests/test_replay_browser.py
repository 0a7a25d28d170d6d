"""A replay page in a real browser: Debian's chromium, headless, driven through chromedriver by
Selenium. The page loads from a file with no script error, draws as many pedestrians as were
recorded, and its scrubber, keys, colour toggle and pedestrian clicks change what it shows.

.ci/run installs chromium and chromedriver where they are missing; elsewhere these tests are
skipped with a note on how to install them (in CI, with ``CI`` set, they fail instead)."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

import baselines
from guide_env.build import build_world
from guide_env.viz.recording import EpisodeRecorder, Recording
from guide_env.viz.replay_page import write_replay
from harness import policies

webdriver = pytest.importorskip("selenium.webdriver")
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402

CHROMIUM, CHROMEDRIVER = shutil.which("chromium"), shutil.which("chromedriver")
if CHROMIUM is None or CHROMEDRIVER is None:
    reason = "needs chromium and chromedriver: apt-get install chromium chromium-driver"
    if os.environ.get("CI"):
        pytest.fail(reason, pytrace=False)
    pytest.skip(reason, allow_module_level=True)

# as a root process in a closed network needs them (no sandbox, no background connections)
FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1300,850",
)


# the paper's robot, one that drives and sees only what is in sight (its path and view drawn),
# and one that may be sent to waiting points (drawn too)
SEEING = {"robot_motion": "drive", "sensing": "line_of_sight"}
BODIES = {"lump": {}, "seeing": SEEING, "waiting": {**SEEING, "waiting": "points"}}


@pytest.fixture(scope="module", params=list(BODIES))
def recording(request) -> Recording:
    world = build_world("II", 1, inflow=0.1, duration=300.0, **BODIES[request.param])
    recorder = EpisodeRecorder("now")
    baselines.run_episode(world, [policies.make("now", world)], 1, recorder)
    return recorder.recordings[0]


@pytest.fixture(scope="module")
def page(recording: Recording, tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("replay")
    path = write_replay(recording, folder / "episode.html")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (*FLAGS, f"--user-data-dir={folder / 'profile'}"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    service = webdriver.ChromeService(executable_path=CHROMEDRIVER)  # no driver download
    driver = webdriver.Chrome(service=service, options=options)
    try:
        driver.get(path.as_uri())
        yield driver
    finally:
        driver.quit()


def js(driver, script: str, *args):
    return driver.execute_script(f"return {script}", *args)


def text(driver, element_id: str) -> str:
    """An element's text, read in one call: the page rebuilds its panels at every draw, so an
    element found first may be gone when its text is asked for."""
    return js(driver, "document.getElementById(arguments[0]).innerText", element_id)


def canvas_image(driver) -> str:
    return js(driver, "document.getElementById('map').toDataURL()")


def test_page_loads_without_script_errors(page, recording):
    assert js(page, "window.guideReplayErrors") == []
    severe = [e for e in page.get_log("browser") if e["level"] == "SEVERE"]
    assert severe == []
    assert js(page, "guideReplay.frames") == len(recording.steps)
    assert page.find_element(By.ID, "title").text.startswith("now, Domain II")


def test_drawn_pedestrians_are_the_recorded_ones(page, recording):
    counts = np.asarray(recording.counts)
    frames = [int(np.argmax(counts)), int(np.flatnonzero(counts)[0]), len(counts) // 2, 0]
    for f in frames:
        js(page, "guideReplay.seek(arguments[0])", f)
        assert js(page, "guideReplay.frame()") == f
        assert js(page, "guideReplay.drawnPedestrians()") == counts[f]
        assert text(page, "count") == str(counts[f])
        want = recording.steps[f] * recording.world.config.dt
        assert js(page, "guideReplay.time()") == pytest.approx(want)
    assert counts.max() > 3


def test_the_scrubber_moves_the_view(page, recording):
    js(page, "guideReplay.seek(0)")
    before, clock = canvas_image(page), text(page, "clock")
    scrubber = page.find_element(By.ID, "scrubber")
    width = scrubber.size["width"]
    ActionChains(page).move_to_element_with_offset(scrubber, int(0.2 * width), 0).click().perform()
    frame = js(page, "guideReplay.frame()")
    n = len(recording.steps)
    assert abs(frame - 0.7 * (n - 1)) < 0.05 * n  # clicked at 70% of its length
    assert int(scrubber.get_attribute("value")) == frame
    assert text(page, "clock") != clock
    assert canvas_image(page) != before


def test_keys_step_and_play(page):
    js(page, "guideReplay.seek(10)")
    body = page.find_element(By.TAG_NAME, "body")
    body.send_keys(Keys.ARROW_RIGHT)
    assert js(page, "guideReplay.frame()") == 11
    ActionChains(page).key_down(Keys.SHIFT).send_keys(Keys.ARROW_LEFT).key_up(Keys.SHIFT).perform()
    assert js(page, "guideReplay.frame()") == 1
    body.send_keys(Keys.SPACE)  # play at the default 10x: about 7 decisions a second
    time.sleep(1.0)
    body.send_keys(Keys.SPACE)
    played = js(page, "guideReplay.frame()")
    assert played > 2
    time.sleep(0.3)
    assert js(page, "guideReplay.frame()") == played  # paused


def test_colour_toggle_and_a_clicked_pedestrian(page, recording):
    f = int(np.argmax(recording.counts))
    js(page, "guideReplay.seek(arguments[0])", f)
    before = canvas_image(page)
    page.find_element(By.CSS_SELECTOR, "input[name=colour][value=uncertain]").click()
    assert canvas_image(page) != before
    first = int(recording.rows["ids"][f][0])
    x, y = js(page, "guideReplay.screenPosition(arguments[0])", first)
    canvas = page.find_element(By.ID, "map")
    size = canvas.size
    dx, dy = int(x - size["width"] / 2), int(y - size["height"] / 2)
    ActionChains(page).move_to_element_with_offset(canvas, dx, dy).click().perform()
    picked = js(page, "guideReplay.selected()")
    assert picked in {int(i) for i in recording.rows["ids"][f]}  # the nearest, if others touch
    panel = text(page, "belief")
    assert f"#{picked}" in panel
    assert "P(uncertain)" in panel and "mode: " in panel
    js(page, "guideReplay.seek(0)")
    assert "not in the map now" in text(page, "belief")


@pytest.mark.parametrize("select", ["abc", "99999", "-1", "2.5"])
def test_a_link_to_a_moment_with_a_bad_pedestrian_still_plays(page, select):
    url = page.current_url.split("#")[0]
    page.get("about:blank")  # a new hash alone would not load the page again
    page.get(f"{url}#t=100&ghosts=1&select={select}")
    assert js(page, "window.guideReplayErrors") == []
    assert js(page, "guideReplay.time()") == pytest.approx(100, abs=1.6)
    assert js(page, "guideReplay.selected()") == -1
    assert page.find_element(By.ID, "ghosts").is_selected()


def test_screenshot_shows_the_map(page, tmp_path: Path):
    js(page, "guideReplay.seek(guideReplay.frames - 1)")
    shot = tmp_path / "replay.png"
    assert page.save_screenshot(str(shot))
    assert shot.stat().st_size > 10_000
