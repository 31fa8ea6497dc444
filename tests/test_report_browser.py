"""report.html in a real browser (headless Chromium: every image loads, nothing overflows the page, at a desk and
on a phone) and report.pdf from the same HTML (WeasyPrint: pages that are not blank). Skipped, with the reason,
where Chromium, WeasyPrint or pdftoppm is not installed (``.ci/run`` installs Debian's chromium and poppler-utils).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from mission.post_flight.evidence import EvidenceSite
from mission.record.records import FlightEvent, FlightSummary
from mission.post_flight.inspection import Coverage, DiameterProfile, Finding, Inspection, RopeInspection
from mission.load.mission_file import Mission
from mission.post_flight.report import REPORT_HTML, write_pdf, write_report
from mission.post_flight.verdicts import NOT_INSPECTED, OK, REPLACE, Reason, RopeVerdict, builtin_kinds, mission_broken_wire_limits

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed (apt-get install chromium)")
SCREENSHOTS = os.environ.get("ROPESCOUT_SCREENSHOTS")
"""A folder to keep the screenshots in, to look at them."""

CHECK = """<script>
window.addEventListener("load", () => {
  const images = [...document.images];
  const broken = images.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute("src"));
  const width = document.documentElement.clientWidth;
  const wide = [...document.body.querySelectorAll("body > *, section > *, .plots > *, .wide")]
    .filter(e => e.getBoundingClientRect().right > width + 1).map(e => e.tagName + "." + e.className);
  const out = document.createElement("pre");
  out.id = "check";
  out.textContent = JSON.stringify({images: images.length, broken, wide, scroll: document.documentElement.scrollWidth, width});
  document.body.appendChild(out);
});
</script></body>"""
ROPE_LENGTH_M = 12.0


def mission() -> Mission:
    return Mission.model_validate({
        "mission": "tower-b-lift-2",
        "building": {"rope_length_m": ROPE_LENGTH_M, "name": "Tower B, a building with a long name on a long street", "lift": "lift 2"},
        "ropes": {"count": 4, "construction": "8x19 Seale"},
        "inspection": {"inspector": "A. Engineer"},
        "stages": [{"name": "takeoff"}],
    })


def coverage(spans_m: list[tuple[float, float]]) -> Coverage:
    inspected_m = sum(hi - lo for lo, hi in spans_m)
    return Coverage(ROPE_LENGTH_M, spans_m, inspected_m, inspected_m / ROPE_LENGTH_M)


def frame_with_ropes() -> np.ndarray:
    image = np.full((240, 320, 3), 25, np.uint8)
    for x in (110, 140, 170, 200):
        cv2.rectangle(image, (x, 0), (x + 9, 239), (200, 200, 200), -1)
    cv2.rectangle(image, (140, 100), (149, 140), (40, 90, 200), -1)  # a rust patch on the second rope
    return image


def report_folder(folder: Path) -> Path:
    image = frame_with_ropes()
    site = EvidenceSite((140, 100, 10, 40), 140.0, 150.0, 1.2)
    profile = tuple((0.1 * i, 9.95 - 0.6 * (60 <= i <= 70)) for i in range(120))
    rust = Finding(1, "rust", 4.0, 4.4, 0.8, 20, 7, site, REPLACE, evidence_image=image)
    thin = Finding(2, "undersize", 6.0, 7.0, 0.06, 30, 9, site, REPLACE, evidence_image=image)
    ropes = [
        RopeInspection(0, RopeVerdict(NOT_INSPECTED, [(9.9, 12.0)]), coverage([(0.0, 9.9)]), DiameterProfile(9.9, 9.8, 3.0, profile[:99]), []),
        RopeInspection(1, RopeVerdict(REPLACE, [], [Reason(REPLACE, "rust", "rust at 4.00 to 4.40 m, severity 0.80", 4.0)]),
                       coverage([(0.0, 12.0)]), DiameterProfile(9.9, 9.8, 3.0, profile), [rust]),
        RopeInspection(2, RopeVerdict(REPLACE, [], [Reason(REPLACE, "diameter", "smallest diameter 9.35 mm", 6.5)]),
                       coverage([(0.0, 12.0)]), DiameterProfile(9.9, 9.35, 6.5, profile), [thin]),
        RopeInspection(3, RopeVerdict(OK, []), coverage([(0.0, 12.0)]), DiameterProfile(9.9, 9.8, 3.0, profile), []),
    ]
    inspection = Inspection(coverage([(0.0, 12.0)]), ropes, [FlightEvent(53.1, "top of the rope reached at 12.01 m")], 77.0, 94.8,
                            builtin_kinds(mission()), mission_broken_wire_limits(mission()))
    summary = FlightSummary("tower-b-lift-2", "complete", True, 77.4, 94.8, "mission complete", 12.05)
    write_report(folder, mission(), summary, inspection, [FlightEvent(0.0, "take-off")])
    return folder


def chromium(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", *args],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.slow
@needs_chromium
@pytest.mark.parametrize(("width", "height"), [(1280, 900), (412, 915)])
def test_report_html_loads_every_image_and_fits_the_page(tmp_path, width, height):
    folder = report_folder(tmp_path / "flight")
    page = folder / "checked.html"
    page.write_text((folder / REPORT_HTML).read_text(encoding="utf-8").replace("</body>", CHECK), encoding="utf-8")
    done = chromium(f"--window-size={width},{height}", "--virtual-time-budget=5000", "--dump-dom", page.as_uri())
    found = re.search(r'<pre id="check">(.*?)</pre>', done.stdout)
    assert found, done.stderr[-2000:]
    check = json.loads(found.group(1).replace("&quot;", '"'))
    assert check["images"] == 2 and check["broken"] == []  # both evidence crops load
    assert check["wide"] == [] and check["scroll"] <= check["width"], check
    shot = Path(SCREENSHOTS or tmp_path) / f"report-{width}.png"
    chromium(f"--window-size={width},{height * 3}", f"--screenshot={shot}", (folder / REPORT_HTML).as_uri())
    image = cv2.imread(str(shot))
    assert image is not None and image.shape[1] == width and image.std() > 10  # a page, not a blank


@pytest.mark.slow
@needs_chromium
def test_report_html_prints_from_chromium(tmp_path):
    folder = report_folder(tmp_path / "flight")
    pdf = tmp_path / "printed.pdf"
    chromium("--no-pdf-header-footer", f"--print-to-pdf={pdf}", (folder / REPORT_HTML).as_uri())
    assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 20_000


@pytest.mark.slow
def test_report_pdf_from_the_same_html(tmp_path):
    pytest.importorskip("weasyprint", reason="WeasyPrint is not installed (pip install 'ropescout[pdf]')")
    folder = report_folder(tmp_path / "flight")
    pdf = write_pdf(folder)
    assert pdf.read_bytes()[:5] == b"%PDF-"
    if shutil.which("pdftoppm") is None:
        pytest.skip("pdftoppm is not installed (apt-get install poppler-utils): the pages were not looked at")
    subprocess.run(["pdftoppm", "-r", "40", "-png", str(pdf), str(tmp_path / "page")], check=True, timeout=120)
    pages = sorted(tmp_path.glob("page*.png"))
    assert len(pages) >= 2
    for path in pages:
        page = cv2.imread(str(path))
        assert page.shape[0] > page.shape[1]  # A4 upright
        assert (page < 200).mean() > 0.005, path  # something printed on it
    if SCREENSHOTS:
        for path in pages:
            shutil.copy(path, Path(SCREENSHOTS) / f"pdf-{path.name}")
