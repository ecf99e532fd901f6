"""Review pages and the batch index: written offline and atomically, checked as files and
in a real headless Chromium (skipped with a message when it or Selenium is missing)."""

from __future__ import annotations

import dataclasses
import html
import re
import shutil
import struct
import tempfile
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest

pytest.importorskip("plotly", reason="review pages need plotly (the review extra)")

from o3d_cpun import CompletionConfig, complete_points  # noqa: E402
from o3d_cpun.core.evaluation import shapes  # noqa: E402
from o3d_cpun.errors import ConfigError, InputError  # noqa: E402
from o3d_cpun.batch.job import Outcome  # noqa: E402
from o3d_cpun.review.page import (PLOT_DIV_ID, batch_rows, page_row, review_html,
                                  review_row, thumbnail_png, write_review_index)

SMALL = CompletionConfig(epochs=30, restarts=1, max_fit_points=300)
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def result():
    p = shapes.ellipsoid(2500, 0)[0]
    cut = shapes.cut_cap(p, [0.8, 0.5, 0.3], np.radians(35))
    r = complete_points(p[~cut], config=SMALL)
    assert r.n_completed > 0
    return r


@pytest.fixture(scope="module")
def nothing():
    """A closed ellipsoid: nothing is missing, nothing completed."""
    r = complete_points(shapes.ellipsoid(3000, 1)[0], config=SMALL)
    assert r.n_completed == 0 and r.report["nothing_completed"]
    return r


def _counts(result):
    return int((~result.completed_mask).sum()), int(result.completed_mask.sum())


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


# --- the page as a file -----------------------------------------------------------------

def test_review_page_needs_no_network(result, tmp_path):
    text = _text(review_html(result, tmp_path / "r.html"))
    assert "plotly.js v" in text                    # the library itself is inside
    # the markup around the scripts loads nothing (the browser test checks the scripts)
    markup = re.sub(r"<script[^>]*>.*?</script>", "<script></script>", text, flags=re.S)
    assert "<link" not in markup and "@import" not in markup
    assert not re.search(r'(src|href)\s*=\s*["\']?(https?:)?//', markup)
    assert not re.search(r"<script[^>]+src", text)
    assert f'id="{PLOT_DIV_ID}"' in text


def test_review_page_says_how_many_points_it_shows(result, tmp_path):
    n_obs, n_new = _counts(result)
    text = _text(review_html(result, tmp_path / "all.html"))
    assert f"showing {n_obs:,} of {n_obs:,} observed points" in text
    assert "subsample" not in text
    text = _text(review_html(result, tmp_path / "few.html", max_points=300))
    assert f"showing {300 - min(n_new, 150):,} of {n_obs:,} observed points" in text
    assert f"{min(n_new, 150):,} of {n_new:,} completed points" in text
    assert "seeded subsample" in text


def test_review_subsample_is_seeded(result, tmp_path):
    a = review_html(result, tmp_path / "a.html", max_points=300).read_bytes()
    b = review_html(result, tmp_path / "b.html", max_points=300).read_bytes()
    c = review_html(result, tmp_path / "c.html", max_points=300, seed=1).read_bytes()
    assert a == b and a != c


def test_review_page_lists_the_report(result, tmp_path):
    rep = result.report
    text = _text(review_html(result, tmp_path / "r.html", title="scan <one> & two"))
    assert "<title>scan &lt;one&gt; &amp; two</title>" in text and "<one>" not in text
    table = text[text.index('<table class="report">'):]
    for label, value in [("Points in", f"{rep['points_in']:,}"),
                         ("Points added", f"{rep['points_added']:,}"),
                         ("Missing regions", str(len(rep["regions"]))),
                         ("Network", rep["fit"]["network"]),
                         ("Epochs", f"{rep['fit']['epochs_run']} of {rep['config']['epochs']}"),
                         ("Seconds", f"{rep['seconds']['total']:.2f} s"),
                         ("Nothing completed", "no"), ("Warnings", "none")]:
        assert re.search(rf"<th>{label}</th><td>{re.escape(value)}", table), label


def test_review_page_says_why_nothing_was_completed(nothing, tmp_path):
    rep = nothing.report
    with_warning = dataclasses.replace(nothing, report=dataclasses.replace(
        rep, warnings=["a <warning> given"]))
    text = _text(review_html(with_warning, tmp_path / "n.html"))
    n = len(nothing.points)
    assert f"showing {n:,} of {n:,} observed points and 0 of 0 completed points" in text
    assert html.escape(rep["nothing_completed"]) in text
    assert "a &lt;warning&gt; given" in text


def test_review_page_replaces_the_file_atomically(result, tmp_path):
    out = tmp_path / "r.html"
    out.write_text("old")
    assert review_html(result, out) == out
    assert _text(out).startswith("<!DOCTYPE html>")
    assert sorted(f.name for f in tmp_path.iterdir()) == ["r.html"]     # no temporary left


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(max_points=1), ConfigError, "at least 2"),
    (dict(max_points=2.5), ConfigError, "whole number"),
    (dict(observed_color=(0, 0, 2)), ConfigError, "observed_color"),
    (dict(title=3), ConfigError, "title"),
    (dict(colorscale="no such scale"), ConfigError, "plotly colour scale"),
])
def test_review_refuses_bad_arguments_and_keeps_the_old_page(result, tmp_path, kwargs,
                                                             error, match):
    out = tmp_path / "r.html"
    out.write_text("old")
    with pytest.raises(error, match=match):
        review_html(result, out, **kwargs)
    assert _text(out) == "old"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["r.html"]


def test_review_refuses_what_is_not_a_result(tmp_path):
    with pytest.raises(InputError, match="CompletionResult"):
        review_html(np.zeros((4, 3)), tmp_path / "r.html")


def test_review_page_carries_its_index_row(result, tmp_path):
    page = review_html(result, tmp_path / "r.html", title="scan 1")
    row = page_row(page)
    assert row["name"] == "scan 1" and row["page"] == str(page) and row["status"] == "done"
    assert row["points_in"] == result.report["points_in"]
    assert row["points_added"] == result.n_completed
    assert row["regions"] == len(result.report["regions"])
    assert row["thumbnail_png_bytes"] == thumbnail_png(result)
    assert page_row(page, name="other")["name"] == "other"


def test_page_row_refuses_a_page_it_did_not_write(tmp_path):
    (tmp_path / "x.html").write_text("<html><head></head><body>hi</body></html>")
    with pytest.raises(InputError, match="not a review page"):
        page_row(tmp_path / "x.html")
    with pytest.raises(InputError, match="cannot be read"):
        page_row(tmp_path / "missing.html")


def _image(png: bytes) -> np.ndarray:
    """The pixels (h, w, 3) of an 8-bit RGB PNG with one IDAT chunk and no filters."""
    import zlib
    w, h = struct.unpack(">II", png[16:24])
    n = struct.unpack(">I", png[33:37])[0]
    raw = zlib.decompress(png[41:41 + n])
    return np.frombuffer(raw, np.uint8).reshape(h, 1 + 3 * w)[:, 1:].reshape(h, w, 3)


def _has(img: np.ndarray, rgb) -> bool:
    return bool((img == np.asarray(rgb, np.uint8)).all(axis=-1).any())


def test_thumbnail_is_a_png_of_the_asked_size(result):
    png = thumbnail_png(result, (96, 64))
    assert png[:8] == PNG
    assert _image(png).shape == (64, 96, 3)


def test_thumbnail_colours_completed_points_by_confidence(result):
    mask = result.completed_mask
    low = dataclasses.replace(result, confidence=np.where(mask, 0.0, 1.0))
    high = dataclasses.replace(result, confidence=np.ones(len(mask)))
    plasma_0, plasma_1 = (13, 8, 135), (240, 249, 33)     # the ends of the Plasma scale
    a, b = _image(thumbnail_png(low)), _image(thumbnail_png(high))
    assert _has(a, plasma_0) and not _has(a, plasma_1)
    assert _has(b, plasma_1) and not _has(b, plasma_0)
    c = _image(thumbnail_png(low, colorscale="Viridis"))
    assert _has(c, (68, 1, 84)) and not _has(c, plasma_0)  # Viridis at 0


# --- the index as a file ----------------------------------------------------------------

def _rows(result, nothing, folder: Path) -> list[dict]:
    pages = [review_html(result, folder / "a dir" / "scan #1.html", title="scan #1"),
             review_html(nothing, folder / "closed.html", title="closed")]
    rows = [page_row(p) for p in pages]
    rows[0]["page"] = "a dir/scan #1.html"         # relative
    rows.append(dict(name="broken", page=None, points_in=None, points_added=None,
                     regions=None, seconds=0.02, status="failed",
                     error="broken.ply: not a PLY file", thumbnail_png_bytes=None))
    return rows                                     # rows[1]["page"] is absolute


def test_index_links_every_page_relative_to_itself(result, nothing, tmp_path):
    rows = _rows(result, nothing, tmp_path)
    index = write_review_index(rows, tmp_path / "index.html")
    hrefs = re.findall(r'<a href="([^"]+)"', _text(index))
    assert hrefs == ["a%20dir/scan%20%231.html", "closed.html"]
    for h in hrefs:
        assert (index.parent / unquote(h)).is_file()
    assert "not a PLY file" in _text(index) and "2 done, 1 failed" in _text(index)


def test_index_rows_are_checked(tmp_path):
    with pytest.raises(InputError, match=r"rows\[0\].*name"):
        write_review_index([{"page": "a.html"}], tmp_path / "i.html")
    with pytest.raises(InputError, match="PNG"):
        write_review_index([{"name": "a", "thumbnail_png_bytes": b"GIF89a"}],
                           tmp_path / "i.html")
    assert not (tmp_path / "i.html").exists()


def test_batch_rows_join_outcomes_and_pages(result, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    page = review_html(result, Path("out") / "a.html", title="a.ply")   # relative
    outcomes = [Outcome("in/a.ply", "out/a.ply", "done", 10, 5, 1.5),
                Outcome("in/b.ply", "out/b.ply", "failed", error="bad file"),
                Outcome("in/c.ply", "out/c.ply", "done", 7, 0, 0.5, note="nothing missing")]
    rows = batch_rows(outcomes, [page, None, tmp_path / "gone.html"], ["a", "b", "c"])
    assert [r["name"] for r in rows] == ["a", "b", "c"]
    assert rows[0]["page"] == str(tmp_path / "out" / "a.html")
    assert rows[0]["thumbnail_png_bytes"][:8] == PNG
    assert rows[0]["regions"] == len(result.report["regions"])
    assert (rows[0]["points_in"], rows[0]["points_added"], rows[0]["seconds"]) == (10, 5, 1.5)
    assert rows[1]["status"] == "failed" and rows[1]["page"] is None
    assert rows[1]["error"] == "bad file"
    assert rows[2]["page"] is None and rows[2]["note"] == "nothing missing"
    with pytest.raises(InputError, match="one page and one name per outcome"):
        batch_rows(outcomes, [page], None)
    # the index links the page from its own folder, wherever the batch ran
    index = write_review_index(rows, Path("elsewhere") / "index.html")
    assert re.findall(r'<a href="([^"]+)"', _text(index)) == ["../out/a.html"]


def test_review_row_describes_the_result(result):
    row = review_row(result, "s", "s.html", thumbnail=False)
    assert row == {"name": "s", "page": "s.html", "points_in": result.report["points_in"],
                   "points_added": result.n_completed,
                   "regions": len(result.report["regions"]),
                   "seconds": result.report["seconds"]["total"], "status": "done",
                   "note": "", "thumbnail_png_bytes": None}


# --- in a real browser ------------------------------------------------------------------

def _find(*names: str) -> str | None:
    for n in names:
        p = shutil.which(n)
        if p:
            return p
    return None


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium through Selenium, with a fresh profile and nothing that calls
    out (no background networking, updates, sync or QUIC)."""
    webdriver = pytest.importorskip(
        "selenium.webdriver", reason="the browser tests need selenium: pip install selenium "
        "(the test extra)")
    from selenium.webdriver.chrome.service import Service
    binary = _find("chromium", "chromium-browser", "google-chrome")
    driver = _find("chromedriver")
    if binary is None or driver is None:
        pytest.skip("the browser tests need Chromium and its driver: apt-get install "
                    "chromium chromium-driver (found: "
                    f"browser {binary or 'none'}, driver {driver or 'none'})")
    profile = tempfile.mkdtemp(prefix="o3d-cpun-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = binary
    for a in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
              "--no-first-run", "--disable-background-networking",
              "--disable-component-update", "--disable-sync",
              # WebGL without a GPU is SwiftShader; Chromium asks for this opt-in to use it
              "--enable-unsafe-swiftshader", "--window-size=1200,900",
              f"--user-data-dir={profile}"):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    try:
        drv = webdriver.Chrome(service=Service(driver), options=opts)
    except Exception as e:                          # a broken install: say so, do not fail
        shutil.rmtree(profile, ignore_errors=True)
        pytest.skip(f"Chromium did not start under Selenium: {str(e).splitlines()[0]}")
    drv.set_page_load_timeout(60)
    yield drv
    drv.quit()
    shutil.rmtree(profile, ignore_errors=True)


#: The number of values of a plotly array, in the page's data: a plain array or the
#: base64 typed array ({dtype, bdata}) plotly.py writes for NumPy input.
_LENGTH_JS = """
function n(a) {
  if (a === undefined || a === null) return -1;
  if (a.length !== undefined) return a.length;
  var size = {f8: 8, f4: 4, i4: 4, u4: 4, i2: 2, u2: 2, i1: 1, u1: 1}[a.dtype];
  return atob(a.bdata).length / size;
}
"""


def _open(browser, path: Path) -> list[str]:
    """Load ``path``; the SEVERE messages of its browser log (errors, failed loads)."""
    browser.get_log("browser")                      # drop what earlier pages logged
    browser.get(path.resolve().as_uri())
    return _severe(browser)


def _wait_plot(browser):
    from selenium.webdriver.support.ui import WebDriverWait
    WebDriverWait(browser, 60).until(lambda d: d.execute_script(
        "var g = document.querySelector('.plotly-graph-div');"
        "return !!(g && g._fullData && g._fullData.length === 2 && "
        "g.querySelector('canvas'));"))


def _severe(browser) -> list[str]:
    return [e["message"] for e in browser.get_log("browser") if e["level"] == "SEVERE"]


#: The page the browser tests load shows at most this many points (a subsample).
SHOWN = 1500


@pytest.fixture(scope="module")
def shown(browser, result, tmp_path_factory):
    """A review page of ``result``, loaded once (a page is megabytes of
    JavaScript): ``(browser, errors while loading)``."""
    page = review_html(result, tmp_path_factory.mktemp("shown") / "r.html",
                       max_points=SHOWN)
    errors = _open(browser, page)
    _wait_plot(browser)
    return browser, errors + _severe(browser)


def _lengths(browser) -> list[list[int]]:
    return browser.execute_script(_LENGTH_JS + """
        var d = document.querySelector('.plotly-graph-div').data;
        return d.map(function (t) { return [n(t.x), n(t.y), n(t.z)]; });""")


def _drawn(browser) -> list[int]:
    """The lengths of the arrays plotly decoded and drew."""
    return browser.execute_script(
        "return document.querySelector('.plotly-graph-div')._fullData"
        ".map(function (t) { return t.x.length; });")


def test_review_page_loads_offline_in_a_browser_without_errors(shown):
    browser, errors = shown
    assert errors == []
    assert browser.execute_script(
        "return performance.getEntriesByType('resource').length") == 0   # nothing fetched
    assert "WebGL is not supported" not in browser.find_element("tag name", "body").text


def test_review_traces_hold_the_points_the_page_announces(shown, result):
    browser, _ = shown
    n_obs, n_new = _counts(result)
    k_new = min(n_new, SHOWN // 2)
    k_obs = min(n_obs, SHOWN - k_new)
    assert k_obs < n_obs                            # the case subsamples
    assert _lengths(browser) == [[k_obs] * 3, [k_new] * 3]
    assert _drawn(browser) == [k_obs, k_new]
    text = browser.find_element("tag name", "body").text
    assert f"showing {k_obs:,} of {n_obs:,} observed points" in text


def test_completed_trace_has_a_confidence_colour_bar(shown, result):
    browser, _ = shown
    marker = browser.execute_script("""
        var t = document.querySelector('.plotly-graph-div')._fullData;
        return [t[0].marker.showscale || false, t[1].marker.showscale, t[1].marker.cmin,
                t[1].marker.cmax, t[1].marker.colorbar.title.text, t[1].marker.color.length,
                document.querySelectorAll('.plotly-graph-div .colorbar').length];""")
    assert marker == [False, True, 0, 1, "confidence", result.n_completed, 1]


def test_review_buttons_show_one_layer(shown):
    from selenium.webdriver.common.by import By
    browser, _ = shown
    visible = ("return document.querySelector('.plotly-graph-div')._fullData"
               ".map(function (t) { return t.visible; });")
    buttons = {b.text: b for b in browser.find_elements(By.CSS_SELECTOR, ".updatemenu-button")}
    assert set(buttons) == {"both", "observed", "completed"}
    try:
        buttons["completed"].click()
        assert browser.execute_script(visible) == [False, True]
        buttons["observed"].click()
        assert browser.execute_script(visible) == [True, False]
    finally:
        buttons["both"].click()
    assert browser.execute_script(visible) == [True, True]
    assert _severe(browser) == []


def test_index_in_a_browser_links_every_page(browser, result, nothing, tmp_path):
    rows = _rows(result, nothing, tmp_path)
    index = write_review_index(rows, tmp_path / "index.html")
    assert _open(browser, index) == []
    links = browser.execute_script(
        "return Array.prototype.map.call(document.querySelectorAll('#scans a'),"
        " function (a) { return a.href; });")
    want = [(tmp_path / "a dir" / "scan #1.html").resolve(),
            (tmp_path / "closed.html").resolve()]
    assert [Path(unquote(x[len("file://"):])) for x in links] == want
    assert all(w.is_file() for w in want)
    thumbs = browser.execute_script(
        "return Array.prototype.map.call(document.querySelectorAll('#scans img'),"
        " function (i) { return i.complete && i.naturalWidth > 0; });")
    assert thumbs == [True, True]                   # the inline thumbnails decode


def test_index_sorts_rows_by_a_clicked_column(browser, result, nothing, tmp_path):
    rows = _rows(result, nothing, tmp_path)
    rows.append(dict(rows[0], name="zzz", points_added=1, page=None))
    index = write_review_index(rows, tmp_path / "index.html")
    assert _open(browser, index) == []
    names = ("return Array.prototype.map.call(document.querySelectorAll('#scans tbody tr'),"
             " function (r) { return r.cells[1].textContent; });")
    assert browser.execute_script(names) == ["scan #1", "closed", "broken", "zzz"]
    header = browser.find_element("css selector", 'th[data-key="points_added"]')
    header.click()
    # 0 (closed), 1 (zzz), n (scan #1); the failed scan has no count: last either way
    assert browser.execute_script(names) == ["closed", "zzz", "scan #1", "broken"]
    assert header.get_attribute("aria-sort") == "ascending"
    header.click()
    assert browser.execute_script(names) == ["scan #1", "zzz", "closed", "broken"]
    assert header.get_attribute("aria-sort") == "descending"
    browser.find_element("css selector", 'th[data-key="name"]').click()
    assert browser.execute_script(names) == ["broken", "closed", "scan #1", "zzz"]
    assert _severe(browser) == []


def test_pages_sharing_one_script_load_it_from_beside_them_in_a_browser(browser, result,
                                                                        tmp_path):
    from o3d_cpun.review.page import write_plotly_js
    script = write_plotly_js(tmp_path / "plotly.min.js")
    page = review_html(result, tmp_path / "a" / "b" / "r.html", max_points=SHOWN,
                       plotly_js=script)
    text = page.read_text(encoding="utf-8")
    assert 'src="../../plotly.min.js"' in text
    assert len(text) < 200_000 < script.stat().st_size          # the 4.8 MB are shared
    assert _open(browser, page) == []
    _wait_plot(browser)
    assert _drawn(browser) == [min(_counts(result)[0], SHOWN - min(_counts(result)[1],
                                                                   SHOWN // 2)),
                               min(_counts(result)[1], SHOWN // 2)]


def test_a_page_inlines_the_script_unless_told_to_share_it(result, tmp_path):
    alone = review_html(result, tmp_path / "alone.html", max_points=SHOWN)
    shared = review_html(result, tmp_path / "shared.html", max_points=SHOWN,
                         plotly_js=tmp_path / "p.js")
    assert (tmp_path / "p.js").stat().st_size > 3_000_000        # written when missing
    assert alone.stat().st_size > 3_000_000 > 20 * shared.stat().st_size


def test_observed_points_keep_the_scans_own_colours(tmp_path):
    import o3d_cpun
    o3d = pytest.importorskip("open3d")
    p, _ = shapes.sphere(1500, seed=2)
    p = p[p[:, 2] < 0.6]
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
    pcd.colors = o3d.utility.Vector3dVector(np.tile([0.2, 0.8, 0.4], (len(p), 1)))
    res = o3d_cpun.complete(pcd, CompletionConfig(epochs=20, restarts=1, max_fit_points=200))
    text = review_html(res, tmp_path / "c.html", plotly_js=tmp_path / "p.js").read_text()
    assert '"#33cc66"' in text                                   # 0.2, 0.8, 0.4
    grey = review_html(complete_points(p, CompletionConfig(epochs=20, restarts=1,
                                                          max_fit_points=200)),
                       tmp_path / "g.html", plotly_js=tmp_path / "p.js").read_text()
    assert '"#33cc66"' not in grey and '"color":"rgb(' in grey.replace(" ", "")
