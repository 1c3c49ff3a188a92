"""The 3-D viewer in a real headless browser (Debian chromium, driven by selenium):
no console error, a drawn canvas, the cabin where the run's CSV has it, a slider that moves
the arm."""

from __future__ import annotations

import csv
import pathlib
import shutil
import subprocess

import pytest
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.support.ui import WebDriverWait

from test_controller import regler_binary

CHROMIUM = shutil.which("chromium")
CHROMEDRIVER = shutil.which("chromedriver")


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    d = tmp_path_factory.mktemp("view")
    exe = str(regler_binary())
    subprocess.run([exe, "simulate", "--trajectory", "eq10", "--duration", "6", "--out", str(d), "--name", "run"], check=True, capture_output=True)
    subprocess.run([exe, "view", str(d / "run.csv")], check=True, capture_output=True)
    with open(d / "run.csv") as f:
        rows = {round(float(r["t_s"]), 4): r for r in csv.DictReader(f)}
    return d / "run_view.html", rows


@pytest.fixture(scope="module")
def browser():
    # ./test.sh installs Debian's chromium and chromium-driver; without them this fails (it
    # must not skip: CI runs it).
    assert CHROMIUM and CHROMEDRIVER, "chromium and chromedriver are needed (Debian packages chromium, chromium-driver)"
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ["--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1200,900", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]:
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    yield drv
    drv.quit()


def test_the_page_draws_the_run_without_errors(page, browser):
    path, rows = page
    browser.get(pathlib.Path(path).as_uri())
    WebDriverWait(browser, 30).until(lambda d: d.execute_script("return document.body.dataset.ready === '1'"))
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == [], errors
    assert browser.execute_script("return window.reglerView.pixelStats()") > 20, "the canvas looks blank"
    # The cabin the page draws is where the CSV's actual cabin was, at three times.
    for t in (0.5, 2.96, 5.5):
        shown = browser.execute_script(f"return window.reglerView.setTime({t})")
        assert abs(shown - t) <= 0.02
        cabin = browser.execute_script("return window.reglerView.cabin()")
        row = rows[round(shown, 4)]
        expected = [float(row[f"actual_{c}_m"]) for c in "xyz"]
        assert max(abs(a - b) for a, b in zip(cabin, expected)) < 3e-6, (t, cabin, expected)


def test_an_eight_axis_run_draws_every_axis(tmp_path, browser):
    """The KR 500 on a rail: eight joint balls named as the model's axes, the cabin where the
    CSV has it while the rail moves it sideways."""
    exe = str(regler_binary())
    model = str(pathlib.Path(__file__).resolve().parents[2] / "models" / "kr500_rail.urdf")
    subprocess.run(
        [exe, "simulate", "--model", model, "--trajectory", "sin:y:1.6:0.05", "--objective", "none", "--duration", "6", "--out", str(tmp_path), "--name", "rail"],
        check=True,
        capture_output=True,
    )
    subprocess.run([exe, "view", str(tmp_path / "rail.csv"), "--model", model], check=True, capture_output=True)
    with open(tmp_path / "rail.csv") as f:
        rows = {round(float(r["t_s"]), 4): r for r in csv.DictReader(f)}
    browser.get((tmp_path / "rail_view.html").as_uri())
    WebDriverWait(browser, 30).until(lambda d: d.execute_script("return document.body.dataset.ready === '1'"))
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []
    names = browser.execute_script("return window.reglerView.joints()")
    assert names == ["rail", "A1", "A2", "A3", "A4", "A5", "A6", "C"]
    rails = []
    for t in (0.5, 5.5):
        shown = browser.execute_script(f"return window.reglerView.setTime({t})")
        cabin = browser.execute_script("return window.reglerView.cabin()")
        row = rows[round(shown, 4)]
        # The CSV's rail is in m to 5 decimals (±5 µm), its angles in degrees to 5.
        assert max(abs(a - float(row[f"actual_{c}_m"])) for a, c in zip(cabin, "xyz")) < 1e-5, (t, cabin)
        rails.append(float(row["q1_m"]))
    assert abs(rails[1] - rails[0]) > 0.3, rails


def test_the_slider_moves_the_arm(page, browser):
    path, _ = page
    browser.get(pathlib.Path(path).as_uri())
    WebDriverWait(browser, 30).until(lambda d: d.execute_script("return document.body.dataset.ready === '1'"))
    before = browser.execute_script("return [window.reglerView.time(), window.reglerView.cabin()]")
    browser.execute_script(
        "const s = document.getElementById('slider'); s.value = String(Math.floor(s.max / 2));"
        "s.dispatchEvent(new Event('input'));"
    )
    after = browser.execute_script("return [window.reglerView.time(), window.reglerView.cabin()]")
    assert after[0] > before[0] + 1.0
    assert max(abs(a - b) for a, b in zip(after[1], before[1])) > 0.05
    text = browser.find_element("id", "readout").text
    assert "ω′ =" in text and "closest to a limit" in text


def test_follow_mode_streams_a_growing_daemon_log(tmp_path, browser):
    """`regler view --follow LOG` serves the page and appends the cycles the log gains."""
    exe = str(regler_binary())
    subprocess.run([exe, "simulate", "--trajectory", "eq12", "--duration", "4", "--out", str(tmp_path), "--name", "run"], check=True, capture_output=True)
    with open(tmp_path / "run.csv") as f:
        rows = list(csv.DictReader(f))
    log = tmp_path / "daemon.csv"
    header = "ipoc,t_s,latency_us," + ",".join(f"aipos{i}_deg" for i in range(1, 7)) + ",x_m,y_m,z_m,r_rad,p_rad,h_rad,braking,state\n"

    def line(k, r):
        q = ",".join(r[f"q{i}_deg"] for i in range(1, 7))
        return f"{4 * k},{r['t_s']},30.0,{q},{r['desired_x_m']},{r['desired_y_m']},{r['desired_z_m']},0,0,0,0,running\n"

    with open(log, "w") as f:
        f.write(header)
        for k, r in enumerate(rows[:200]):
            f.write(line(k, r))
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = subprocess.Popen([exe, "view", "--follow", str(log), "--port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        import time

        for _ in range(100):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                time.sleep(0.05)
        browser.get(f"http://127.0.0.1:{port}/")
        WebDriverWait(browser, 30).until(lambda d: d.execute_script("return window.reglerView && window.reglerView.frameCount >= 40"))
        first = browser.execute_script("return window.reglerView.frameCount")
        # A half-written last line must wait for its end.
        with open(log, "a") as f:
            for k, r in enumerate(rows[200:], start=200):
                f.write(line(k, r))
            f.write("999,9.9,30.0,1,2")
        WebDriverWait(browser, 30).until(lambda d: d.execute_script("return window.reglerView.frameCount") > first + 50)
        # Live: the newest frame is shown, and its cabin is where the run's actual cabin was.
        shown = browser.execute_script("return window.reglerView.time()")
        cabin = browser.execute_script("return window.reglerView.cabin()")
        r = next(r for r in rows if abs(float(r["t_s"]) - shown) < 1e-9)
        assert max(abs(a - float(r[f"actual_{c}_m"])) for a, c in zip(cabin, "xyz")) < 3e-6
        assert shown > 3.5
        errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
        assert errors == [], errors
    finally:
        server.kill()
        server.wait()
