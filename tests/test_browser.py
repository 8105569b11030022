"""Pages opened in headless Chromium as a person would: screenshots checked pixel by pixel, DOMs after scripts ran.

Runs wherever Chromium is installed (.ci/run installs it in CI).  Each Chromium run takes a few seconds of
software rendering, so the runs are few and shared between tests (module-scoped fixtures): a framed home
scene, a ``--check`` scene of a deliberately broken model, a replay paused mid-trajectory, a report page at a
narrow width, and the live page with its first slider answer.
"""

from __future__ import annotations

import contextlib
import io
import threading

import numpy as np
import pytest
from quick_jobs import QUICK_JOBS

from rss6_pin import Design
from rss6_pin.analysis.report import Report
from rss6_pin.cli.app import main
from rss6_pin.kinematics.position import home_pose
from rss6_pin.viz.browser import chromium_available, dom, screenshot
from rss6_pin.viz.live import LiveModel, LiveServer
from rss6_pin.viz.pixels import colour_mask, drawing_width_fraction, hue_saturation, is_blank, read_png, regions
from rss6_pin.viz.scene import COUPLER_MARKER_RGB, LEG_RGB, PLATFORM_MARKER_RGB
from rss6_pin.viz.viewer import build_scene

pytestmark = pytest.mark.skipif(not chromium_available(), reason="no Chromium on this machine (.ci/run installs it)")

#: Separated regions must be at least this large [px] to count as a drawn part (a 1280 x 900 screenshot of the
#: framed machine shows each coupler as ~1000-3000 px; grid lines, axes and anti-aliasing specks are < 100).
MIN_REGION_PX = 150
#: The platform's centroid must move at least this far [px] when the platform moves 30 mm in x and y (the
#: framed view puts ~1.5 px per mm at the platform; 42 mm diagonal ≈ 60 px, so 15 px is a safe floor).
MIN_SHIFT_PX = 15.0


def _broken_model():
    """Leg 6's coupler attached 20 mm above A_6 (as in tests/test_viewer.py, repeated: test modules stand alone)."""
    import pinocchio as pin

    from rss6_pin.dynamics.exact import ExactModel

    exact = ExactModel(Design.paper())
    joint = exact.model.getJointId("a_6_1")
    placement = pin.SE3(exact.model.jointPlacements[joint])
    placement.translation = placement.translation + np.array([0.0, 0.020, 0.0])
    exact.model.jointPlacements[joint] = placement
    return exact


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    folder = tmp_path_factory.mktemp("shots")
    with contextlib.redirect_stderr(io.StringIO()) as stderr:  # rss6 view prints the page's console errors there
        assert main(["view", "--png", str(folder / "home.png"), "--html", str(folder / "home.html")]) == 0
        assert main(["view", "--trajectory", "I", "translation", "--fps", "2", "--at", "5",
                     "--png", str(folder / "replay.png")]) == 0
    exact = _broken_model()
    (folder / "broken.html").write_text(build_scene(exact, exact.assemble(*home_pose(exact.design)),
                                                    check=True).html())
    broken = screenshot(folder / "broken.html", folder / "broken.png")
    images = {name: read_png(folder / f"{name}.png") for name in ("home", "replay", "broken")}
    return {"images": images, "hsv": {name: hue_saturation(image) for name, image in images.items()},
            "console": stderr.getvalue(), "broken_errors": broken.errors}


def test_home_scene_fills_the_view_and_shows_six_legs(shots):
    image, hsv = shots["images"]["home"], shots["hsv"]["home"]
    assert image.shape[:2] == (900, 1280)
    assert not is_blank(image)
    assert drawing_width_fraction(hsv[1]) >= 0.25
    legs = regions(colour_mask(hsv, LEG_RGB), MIN_REGION_PX)
    assert legs.count == 6, legs.sizes
    assert "console" not in shots["console"] and shots["broken_errors"] == ()


def test_check_scene_of_a_broken_model_shows_the_gap(shots):
    hsv = shots["hsv"]["broken"]
    # The coupler-end marker (magenta) hides inside the platform's (yellow) where a loop closes: five loops
    # close, so exactly one magenta blob shows, that of the broken leg, beside its yellow marker.
    magenta = regions(colour_mask(hsv, COUPLER_MARKER_RGB), 20)
    yellow = regions(colour_mask(hsv, PLATFORM_MARKER_RGB), 20)
    assert magenta.count == 1, magenta.sizes
    assert yellow.count >= 5
    distances = [np.hypot(*(np.subtract(magenta.centres_px[0], c))) for c in yellow.centres_px]
    assert min(distances) < 60.0  # next to one B_i, not somewhere else in the picture


def test_replay_paused_mid_trajectory_shows_the_platform_moved(shots):
    hsv = shots["hsv"]["replay"]
    assert not is_blank(shots["images"]["replay"]) and drawing_width_fraction(hsv[1]) >= 0.25
    platform_rgb = (0.3, 0.7, 0.35)
    home = regions(colour_mask(shots["hsv"]["home"], platform_rgb), 5000)
    moved = regions(colour_mask(hsv, platform_rgb), 5000)
    assert home.count >= 1 and moved.count >= 1
    shift = np.hypot(*np.subtract(home.centres_px[0], moved.centres_px[0]))
    assert shift > MIN_SHIFT_PX


def test_report_page_fits_a_narrow_window_and_shows_rounding_noise_as_zero(tmp_path):
    report = Report("A report")
    report.heading("Numbers")
    wide = [f"{v:.6e}" for v in np.linspace(1e-3, 7e-3, 12)]
    report.table(["metric", *(f"column {k}" for k in range(12))], [["x", *wide], ["noise", "1e-19", *wide[1:]]])
    page = report.html().replace("</body>", "<script>document.body.dataset.overflow = "
                                 "document.documentElement.scrollWidth > window.innerWidth;"
                                 "document.body.dataset.cellHeights = Array.from(document.querySelectorAll('td'))"
                                 ".map((td) => td.getBoundingClientRect().height).join(',');</script></body>")
    (tmp_path / "report.html").write_text(page)
    result = dom(tmp_path / "report.html", window_px=(480, 800), virtual_time_ms=500)
    assert 'data-overflow="false"' in result.html
    heights = [float(h) for h in result.html.split('data-cell-heights="')[1].split('"')[0].split(",")]
    assert max(heights) < 1.5 * min(heights)  # every cell one line high: no number broken across lines
    assert "<td>0</td>" in result.html and "1e-19" not in result.html
    assert result.errors == ()


def test_live_page_answers_its_sliders_in_a_browser():
    server = LiveServer(LiveModel(Design.paper(), "motors"), port=0)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        result = dom(server.url, virtual_time_ms=1500)
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)
    status = result.html.split('id="rss6-status"')[1].split("</p>")[0]
    assert "closure residual" in status and "condition number 2." in status  # the page's fetch came back
    assert result.errors == ()


_MEASURE = ("<script>document.body.dataset.overflow = document.documentElement.scrollWidth > window.innerWidth;"
            "document.body.dataset.cellHeights = Array.from(document.querySelectorAll('td'))"
            ".map((td) => td.getBoundingClientRect().height).join(',');"
            "document.body.dataset.firstSection = document.querySelector('h2[id]').getBoundingClientRect().top;"
            "</script>")


#: Every job that writes a report folder, and its quick command line (output folder appended).


@pytest.fixture(scope="module")
def job_pages(tmp_path_factory):
    """The index.html of a quick run of every job."""
    folder = tmp_path_factory.mktemp("jobs")
    config = folder / "sweep.toml"
    config.write_text('method = "lhs"\nsamples = 3\nseed = 0\n[fields.r_p]\nrange = [0.13, 0.16]\n')
    pages = {}
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        for job, command in QUICK_JOBS.items():
            out = folder / job
            assert main([*(a.format(config=config) for a in command), "--out", str(out)]) == 0, job
            pages[job] = out / "index.html"
    return pages


@pytest.mark.parametrize("width_px", [760, 1280])
@pytest.mark.parametrize("job", sorted(QUICK_JOBS))
def test_every_jobs_page_fits_the_window_and_opens_on_its_results(job_pages, job, width_px):
    """Each job's index.html at 760 and 1280 px: no horizontal overflow outside the tables' scroll boxes, every
    table cell one line high (no number broken across lines), the first section of results in the first screen,
    and no console error."""
    index = job_pages[job]
    page = index.parent / f"measured-{width_px}.html"
    page.write_text(index.read_text().replace("</body>", _MEASURE + "</body>"))
    result = dom(page, window_px=(width_px, 900), virtual_time_ms=500)
    assert 'data-overflow="false"' in result.html
    heights = [float(h) for h in result.html.split('data-cell-heights="')[1].split('"')[0].split(",")]
    assert max(heights) < 1.5 * min(heights)
    assert float(result.html.split('data-first-section="')[1].split('"')[0]) < 900
    assert result.errors == ()
