"""``results/index.html`` opens in a real browser: headless Chromium loads it from disk with no
console error, every image renders, the tables sort, and a screenshot is kept.

Chromium and its driver are Debian's ``chromium`` and ``chromium-driver``; when either is
missing and the test runs as root with ``apt-get`` (as CI does), it installs them. Selenium
drives the browser with those two binaries given explicitly and ``SE_OFFLINE`` set, so Selenium
Manager never downloads a driver. The screenshot of the page is written to
``test-artifacts/report_index.png`` at the repository root (ignored by git) and its path printed.
The page is built into a temporary copy of the committed results, so the test never writes into
``results/``. The same check, :func:`page_problems`, is shown to fail on a page with a broken
image and on one whose script throws.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest
from filelock import FileLock

webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is in the test extra")
from selenium.webdriver.chrome.options import Options  # noqa: E402 - after the importorskip
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402

from mixopt.harness.html_page import page, table  # noqa: E402
from mixopt.studies.site import build_index  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
ARTIFACTS = ROOT / "test-artifacts"
BROWSERS = ("chromium", "chromium-browser", "google-chrome")
DRIVER = "chromedriver"
#: a PNG that is not one: the browser cannot decode it, so the image has no natural width
BROKEN_PNG = "data:image/png;base64,aGVsbG8gd29ybGQ="


def _binaries() -> tuple[str | None, str | None]:
    return next((shutil.which(b) for b in BROWSERS if shutil.which(b)), None), shutil.which(DRIVER)


def _install_chromium() -> str:
    """Install Debian's chromium and chromium-driver if we may; the reason if we may not."""
    if os.name != "posix" or os.geteuid() != 0 or not shutil.which("apt-get"):
        return "chromium / chromedriver missing and not root with apt-get to install them"
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    cmd = ["apt-get", "install", "-y", "-q", "--no-install-recommends", "chromium", "chromium-driver"]
    if subprocess.run(cmd, env=env, check=False, capture_output=True, timeout=1200).returncode != 0:
        subprocess.run(["apt-get", "update", "-q"], env=env, check=False, capture_output=True, timeout=600)
        res = subprocess.run(cmd, env=env, check=False, capture_output=True, text=True, timeout=1200)
        if res.returncode != 0:
            return f"apt-get install chromium chromium-driver failed: {res.stderr[-500:]}"
    return ""


@pytest.fixture(scope="module")
def driver():
    browser, chromedriver = _binaries()
    if browser is None or chromedriver is None:
        # one install at a time: pytest-xdist workers may reach here together, and dpkg has one lock
        with FileLock(Path(tempfile.gettempdir()) / "mixopt-chromium-install.lock", timeout=1800):
            browser, chromedriver = _binaries()
            why = _install_chromium() if browser is None or chromedriver is None else ""
        browser, chromedriver = _binaries()
        if browser is None or chromedriver is None:
            pytest.skip(why or "chromium installed but not found on PATH")
    os.environ["SE_OFFLINE"] = "true"  # Selenium Manager must not reach for the network
    opts = Options()
    opts.binary_location = browser
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1400,1000", "--allow-file-access-from-files"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(service=Service(executable_path=chromedriver), options=opts)
    drv.set_page_load_timeout(120)
    yield drv
    drv.quit()


def page_problems(drv, url: str) -> list[str]:
    """Load ``url`` and list what is wrong: console errors, images that did not render, no image."""
    drv.get_log("browser")  # drop what earlier pages logged
    drv.get(url)
    out = [f"console: {e['message']}" for e in drv.get_log("browser") if e["level"] == "SEVERE"]
    images = drv.execute_script(
        "return Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth, i.naturalHeight]);")
    out += [f"image {alt!r} did not render" for alt, done, w, h in images if not (done and w > 0 and h > 0)]
    if not images:
        out.append("no image on the page")
    return out


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    """index.html built into a copy of the committed results (JSON, Markdown and figures)."""
    folder = tmp_path_factory.mktemp("results")
    for p in [*RESULTS.glob("*.json"), *RESULTS.glob("*.md"), *RESULTS.glob("*.png")]:
        shutil.copy2(p, folder / p.name)
    return build_index(folder)


def test_the_report_loads_without_errors_and_every_image_renders(driver, report):
    assert page_problems(driver, report.as_uri()) == []
    n_png = len(list(report.parent.glob("*.png")))
    assert driver.execute_script("return document.images.length;") == n_png > 0
    assert driver.execute_script("return document.querySelectorAll('[src^=\"http\"], link[href^=\"http\"]').length;") == 0
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "report_index.png"
    height = driver.execute_script("return document.body.scrollHeight;")
    driver.set_window_size(1400, min(int(height), 16000))  # the whole page, within Chromium's limits
    assert driver.save_screenshot(str(shot)) and shot.stat().st_size > 0
    driver.set_window_size(1400, 1000)
    print(f"\nscreenshot of the report: {shot}")


def test_the_verdict_table_sorts_on_a_header_click(driver, report):
    driver.get(report.as_uri())
    table_el = driver.find_element(By.CSS_SELECTOR, "#verdicts table")
    verdict_col = [th.text for th in table_el.find_elements(By.TAG_NAME, "th")].index("verdict")

    def column():
        return [r.find_elements(By.TAG_NAME, "td")[verdict_col].text for r in table_el.find_elements(By.CSS_SELECTOR, "tbody tr")]

    before = column()
    table_el.find_elements(By.TAG_NAME, "th")[verdict_col].click()
    after = column()
    assert sorted(before) == after and before != after
    table_el.find_elements(By.TAG_NAME, "th")[verdict_col].click()
    assert column() == sorted(before, reverse=True)


def test_the_check_fails_on_a_broken_image(driver, tmp_path):
    bad = tmp_path / "broken.html"
    bad.write_text(page("broken", f'<img src="{BROKEN_PNG}" alt="not a png">' + table(["a"], [["1"]])))
    assert page_problems(driver, bad.as_uri()) == ["image 'not a png' did not render"]


def test_the_check_fails_on_a_script_error(driver, tmp_path, report):
    bad = tmp_path / "throws.html"
    ok_img = next(report.parent.glob("*.png"))
    shutil.copy2(ok_img, tmp_path / ok_img.name)
    bad.write_text(page("throws", f'<img src="{ok_img.name}" alt="fine"><script>undefined_function();</script>'))
    problems = page_problems(driver, bad.as_uri())
    assert len(problems) == 1 and problems[0].startswith("console:") and "undefined_function" in problems[0]


def first_screen_problems(drv, url: str, figures: list[str]) -> list[str]:
    """Load ``url`` in a 1400 x 1000 window and list which of the answer's ``figures`` is not
    wholly in the first screen (above the fold, before any scrolling), or did not render."""
    drv.set_window_size(1400, 1000)
    drv.get(url)
    rows = drv.execute_script(
        "return Array.from(document.querySelectorAll('#answer img')).map(i => {const r = i.getBoundingClientRect();"
        " return [i.alt, r.top, r.bottom, i.naturalWidth, window.innerHeight];});")
    seen = {alt: (top, bottom, w, h) for alt, top, bottom, w, h in rows}
    out = [f"{f} is not in the answer" for f in figures if f not in seen]
    out += [f"{f} did not render" for f in figures if f in seen and seen[f][2] == 0]
    out += [f"{f} is below the first screen (bottom {seen[f][1]:.0f} px of {seen[f][3]} px)" for f in figures
            if f in seen and not (0 <= seen[f][0] and seen[f][1] <= seen[f][3])]
    return out


@pytest.fixture(scope="module")
def suite_report(tmp_path_factory) -> Path:
    """index.html of the committed results with a suite: the committed ``suite.json`` and its
    figures if there is one; until then a small suite computed here (one outside problem, two
    methods, two budgets, 2 runs), its ``quick`` flag cleared in the copy so that the page shows
    it as the answer (this test checks where the answer sits on the page, not its numbers)."""
    import json

    from mixopt.commands import suite as suite_command

    folder = tmp_path_factory.mktemp("with_suite")
    for p in [*RESULTS.glob("*.json"), *RESULTS.glob("*.md"), *RESULTS.glob("*.png")]:
        shutil.copy2(p, folder / p.name)
    if not (RESULTS / "suite.json").is_file():
        small = tmp_path_factory.mktemp("small_suite")
        assert suite_command.main(["--problems", "g6", "--methods", "de,ga", "--budgets", "300,1000", "--runs", "2",
                                   "--out", str(small), "--no-progress", "--jobs", "1"]) == 0
        doc = json.loads((small / "suite.json").read_text())
        doc["quick"] = False
        (folder / "suite.json").write_text(json.dumps(doc))
        for png in small.glob("suite_*.png"):
            shutil.copy2(png, folder / png.name)
    return build_index(folder)


def test_the_answer_and_its_figures_fill_the_first_screen(driver, suite_report):
    from mixopt.studies.answer import ANSWER_FIGURES

    assert first_screen_problems(driver, suite_report.as_uri(), list(ANSWER_FIGURES)) == []
    assert page_problems(driver, suite_report.as_uri()) == []
    order = driver.execute_script("return Array.from(document.querySelectorAll('section')).map(s => s.id);")
    assert order[:2] == ["answer", "verdicts"]  # the answer first, the paper's claims after it
    # every PNG once: the answer's figures are not repeated in the figure section
    assert driver.execute_script("return document.images.length;") == len(list(suite_report.parent.glob("*.png")))


def test_the_first_screen_check_fails_on_a_figure_below_the_fold(driver, tmp_path, suite_report):
    png = next(suite_report.parent.glob("suite_*.png"))
    shutil.copy2(png, tmp_path / png.name)
    low = tmp_path / "low.html"
    low.write_text(page("low", f'<div style="height: 3000px"></div><section id="answer"><img src="{png.name}" '
                               f'alt="{png.name}"></section>'))
    problems = first_screen_problems(driver, low.as_uri(), [png.name])
    assert len(problems) == 1 and "below the first screen" in problems[0]
