"""
The report page in a real headless browser (Chromium or Chrome): it loads without a script or console error, its
tables are laid out and visible, no cell reads None or nan, the runs table has no repeated column and names each run
by its own part (not its group's label again), every image decodes (``naturalWidth > 0``), and a screenshot of it
is not blank.

The browser runs the page with a checking script put first in its ``<head>`` (it records errors from the start, and
at ``load`` writes what it found into the DOM as JSON), and ``--dump-dom`` gives the DOM after the scripts ran. No
Python dependency: the browser is found on the PATH, and the test skips where there is none (CI has none).
"""

import html
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from sb3_lex.analysis import ReportOptions, write_report
from sb3_lex.analysis.synthetic import write_synthetic_run

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")
STUDY_BIN = "Ant [EP] [EPS] [20S] [NOB] | [ORG] [HLT] [256,64]"
STUDY_LEX = "Ant [LEX] [20S] [LT-5] [SL-01] | [HLT,5FWD,CST] [512,128]"
LEX_LABEL = "Ant-v4 [LEX] [20S] [SL-01] | [HLT,5FWD,CST] [512,128]"
MISSING_TEXTS = {"None", "none", "nan", "NaN", "<NA>", "NaT", "undefined", "null"}

# Put first in <head>: records errors from the start; at load, writes what it found into <pre id=...> as JSON
CHECK_SCRIPT = """<script>
(function () {
  var found = {errors: [], console: []};
  window.addEventListener("error", function (event) {
    var target = event.target || {};
    found.errors.push(event.message || ("failed to load " + (target.src || target.href || target.tagName)));
  }, true);
  window.addEventListener("unhandledrejection", function (event) { found.errors.push("rejection: " + event.reason); });
  ["error", "warn"].forEach(function (level) {
    var original = console[level];
    console[level] = function () {
      found.console.push(level + ": " + Array.prototype.join.call(arguments, " "));
      return original.apply(console, arguments);
    };
  });
  function heading(element) {
    for (var node = element.previousElementSibling; node; node = node.previousElementSibling) {
      if (/^H[1-4]$/.test(node.tagName)) return node.innerText.trim();
    }
    return element.parentElement && element.parentElement !== document.body ? heading(element.parentElement) : "";
  }
  window.addEventListener("load", function () {
    found.tables = Array.prototype.map.call(document.querySelectorAll("table"), function (table) {
      var box = table.getBoundingClientRect(), style = getComputedStyle(table);
      return {
        heading: heading(table),
        visible: box.width > 0 && box.height > 0 && style.display !== "none" && style.visibility !== "hidden",
        headers: Array.prototype.map.call(table.querySelectorAll("th"), function (c) { return c.innerText.trim(); }),
        cells: Array.prototype.map.call(table.querySelectorAll("td"), function (c) { return c.innerText.trim(); })
      };
    });
    found.images = Array.prototype.map.call(document.images, function (image) {
      return {alt: image.alt, complete: image.complete, width: image.naturalWidth, height: image.naturalHeight,
              shown: image.getBoundingClientRect().width};
    });
    found.title = document.title;
    var out = document.createElement("pre");
    out.id = "sb3-lex-browser-check";
    out.textContent = JSON.stringify(found);
    document.body.appendChild(out);
  });
})();
</script>"""


def find_browser() -> str | None:
    """:return: the path of a Chromium or Chrome on the PATH (or $SB3_LEX_BROWSER), None when there is none"""
    for name in (os.environ.get("SB3_LEX_BROWSER"), *BROWSERS):
        if name and (path := shutil.which(name)):
            return path
    return None


BROWSER = find_browser()
pytestmark = pytest.mark.skipif(
    BROWSER is None, reason=f"no headless browser on the PATH (looked for {', '.join(BROWSERS)}); apt-get install chromium"
)


def _browser(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    command = [BROWSER, "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
               "--no-first-run", "--hide-scrollbars", "--mute-audio", *args]  # fmt: skip
    try:
        return subprocess.run(command, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{BROWSER} did not finish in {timeout} s: {' '.join(command)}")


@pytest.fixture(scope="module", autouse=True)
def browser_starts() -> None:
    """Skip where the browser found cannot start here (a stub on the PATH, a sandbox it needs)."""
    try:
        result = _browser("--dump-dom", "about:blank", timeout=60)
    except pytest.fail.Exception as error:
        pytest.skip(f"{BROWSER} does not start: {error}")
    if result.returncode != 0 or "<html" not in result.stdout:
        pytest.skip(f"{BROWSER} does not start here (exit {result.returncode}): {result.stderr.strip()[-500:]}")


def _gif(path: Path) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    frames = [Image.new("RGB", (48, 32), (50 * i, 90, 160)) for i in range(3)]
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=100, loop=0)


@pytest.fixture(scope="module")
def report_page(tmp_path_factory) -> Path:
    """A report of runs in the original study's session layout (each run named by its label, no episode count), in
    the package's layout, and in the study's timestamp layout, with a GIF in one run."""
    root = tmp_path_factory.mktemp("browser")
    runs = root / "runs"
    common = dict(n_episodes=30, test_episodes=3)
    write_synthetic_run(runs / "sessions", STUDY_BIN, layout="session", env="Ant", objectives="[ORG] [HLT]",
                        per_episode=False, **common)  # fmt: skip
    write_synthetic_run(runs / "sessions", STUDY_LEX, layout="session", env="Ant", algo="lex_dqn",
                        objectives="[HLT,5FWD,CST]", level=2.0, per_episode=False, **common)  # fmt: skip
    for seed in range(2):
        lex = write_synthetic_run(runs / "logs", LEX_LABEL, algo="lex_dqn", objectives="[HLT,5FWD,CST]", seed=seed,
                                  model_tags=("LEX", "20S", "SL-01"), size="512,128", level=2.0, **common)  # fmt: skip
    _gif(lex / "videos" / "walk.gif")
    out = root / "report"
    options = ReportOptions(reps=100, formats=["png"], max_paths=3)
    write_report([runs], out, options, jobs=1, progress=False)
    return out / "report.html"


def check_in_browser(page: Path) -> dict:
    """:return: what the checking script found, ``page`` (a copy with the script) run in the browser"""
    checked = page.resolve().with_name(page.stem + "_checked.html")
    checked.write_text(page.read_text(encoding="utf-8").replace("<head>", "<head>" + CHECK_SCRIPT, 1), encoding="utf-8")
    result = _browser("--virtual-time-budget=10000", "--dump-dom", checked.as_uri())
    mark = '<pre id="sb3-lex-browser-check">'
    assert mark in result.stdout, f"the checking script wrote nothing (exit {result.returncode}): {result.stderr[-2000:]}"
    return json.loads(html.unescape(result.stdout.split(mark, 1)[1].split("</pre>", 1)[0]))


@pytest.fixture(scope="module")
def browser_check(report_page: Path) -> dict:
    return check_in_browser(report_page)


def test_page_loads_without_errors(browser_check):
    assert browser_check["title"] == "sb3_lex report"
    assert browser_check["errors"] == [] and browser_check["console"] == []


def test_tables_are_visible_and_have_no_missing_text(browser_check):
    tables = browser_check["tables"]
    assert len(tables) >= 4  # group cards, rankings, problems
    for table in tables:
        assert table["visible"], table["heading"]
        bad = [cell for cell in table["cells"] if cell in MISSING_TEXTS or not cell]
        assert not bad, f"table under {table['heading']!r}: cells {bad[:5]}"
    [runs] = [table for table in tables if table["heading"].startswith("Runs by")]
    headers = runs["headers"]
    assert len(headers) == len(set(headers)), headers
    assert "run" in headers and "episodes" in headers
    # the group column stays, each run named by its own part, the missing episode counts of the session runs an em dash
    assert "group" in headers
    for run, group in zip(runs["cells"][headers.index("run") :: len(headers)],
                          runs["cells"][headers.index("group") :: len(headers)], strict=True):  # fmt: skip
        assert group not in run, (run, group)
    episodes = runs["cells"][headers.index("episodes") :: len(headers)]
    assert episodes.count("\u2014") == 2 and len(episodes) == 4


def test_session_runs_alone_are_named_by_their_seed(report_page, tmp_path):
    out = tmp_path / "report"
    write_report([report_page.parents[1] / "runs" / "sessions"], out, ReportOptions(reps=50, formats=["png"], max_paths=0),
                 jobs=1, progress=False)  # fmt: skip
    found = check_in_browser(out / "report.html")
    [runs] = [table for table in found["tables"] if table["heading"].startswith("Runs by")]
    headers = runs["headers"]
    assert "group" in headers and len(headers) == len(set(headers))
    rows = [runs["cells"][i * len(headers) : (i + 1) * len(headers)] for i in range(2)]
    # a session run's folder is its label: the run column names it by its seed, the group column by its label
    assert [row[headers.index("run")] for row in rows] == ["seed 0", "seed 0"]
    assert {row[headers.index("group")] for row in rows} == {STUDY_BIN, STUDY_LEX}
    for table in found["tables"]:
        assert not [cell for cell in table["cells"] if cell in MISSING_TEXTS or not cell], table["heading"]


def test_images_and_the_gif_decode(browser_check):
    images = browser_check["images"]
    assert len(images) >= 5  # figures, sheet, xy paths, the GIF
    for image in images:
        assert image["complete"] and image["width"] > 0 and image["height"] > 0, image["alt"]
        assert image["shown"] > 0, image["alt"]
    gifs = [image for image in images if "walk.gif" in image["alt"]]
    assert len(gifs) == 1 and (gifs[0]["width"], gifs[0]["height"]) == (48, 32)


def test_screenshot_is_not_blank(report_page, tmp_path):
    from PIL import Image

    shot = tmp_path / "report.png"
    result = _browser(f"--screenshot={shot}", "--window-size=1280,2400", "--virtual-time-budget=10000", report_page.as_uri())
    assert shot.is_file(), f"no screenshot (exit {result.returncode}): {result.stderr[-2000:]}"
    pixels = np.asarray(Image.open(shot).convert("L"), dtype=np.float64)
    assert pixels.shape == (2400, 1280)
    # text, tables and figures: many dark pixels and many light ones, not one colour
    assert pixels.std() > 20 and (pixels < 100).mean() > 0.005 and (pixels > 200).mean() > 0.3
