"""``servo-sim lab`` in headless Chromium (Playwright): the page a student uses, driven for real.

The lab is started as the CLI starts it (a subprocess printing its URL); the browser is
Debian's ``chromium`` (``make test`` installs it as root) or ``SERVO_SIM_CHROMIUM``. Without a
browser these tests fail with one line saying so: they are never skipped.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from listening import tcp_listening

from servo_sim.lab.catalog import check_gain
from servo_sim.paths import config_dir

REPO = Path(__file__).resolve().parents[1]
#: The README's picture of the lab; the test retakes it only when asked
#: (``SERVO_SIM_UPDATE_SCREENSHOT=1``), so a test run leaves the checkout as it was.
SCREENSHOT = REPO / "docs" / "img" / "lab.png"
START_TIMEOUT = 60.0
RUN_TIMEOUT = 60_000  # ms, Playwright's unit
#: s the lab may take to stop after Ctrl-C (its ROS run's nodes stop first, each within grace).
STOP_TIMEOUT = 120.0


def chromium_path() -> str:
    path = os.environ.get("SERVO_SIM_CHROMIUM") or shutil.which("chromium")
    if not path:
        pytest.fail(
            "no Chromium for the lab's browser tests: `apt-get install chromium` (make test "
            "does it as root) or set SERVO_SIM_CHROMIUM",
            pytrace=False,
        )
    return path


def _children(pid: int) -> list[int]:
    """Every descendant of ``pid`` (from /proc)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            text = (task / "children").read_text() if (task / "children").exists() else ""
            kids = [int(c) for c in text.split()]
            out += kids
            todo += kids
    return out


def _start_lab(out: Path, *extra: str) -> tuple[str, subprocess.Popen]:
    """``servo-sim lab --port 0 --out OUT EXTRA``: its URL (once printed) and process."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "servo_sim.cli", "lab", "--port", "0", "--out", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + START_TIMEOUT
    line = ""
    while "http://" not in line:
        assert proc.poll() is None, f"servo-sim lab exited: {proc.stderr.read()}"
        assert time.monotonic() < deadline, "servo-sim lab printed no URL in time"
        line = proc.stdout.readline()
    return line.split()[3], proc


@pytest.fixture(scope="module")
def lab(tmp_path_factory) -> Iterator[tuple[str, subprocess.Popen]]:
    """A running ``servo-sim lab --port 0``: its URL and process."""
    url, proc = _start_lab(tmp_path_factory.mktemp("lab"))
    try:
        yield url, proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=30)


def test_the_lab_listens_on_loopback_only(lab) -> None:
    url, proc = lab
    port = int(url.rstrip("/").rsplit(":", 1)[1])
    assert tcp_listening(proc.pid) == {("127.0.0.1", port)}


def test_host_exposes_the_lab_with_a_warning(tmp_path) -> None:
    """``--host 0.0.0.0`` listens on every interface, as asked, and says so on stderr."""
    url, proc = _start_lab(tmp_path / "runs", "--host", "0.0.0.0")
    try:
        port = int(url.rstrip("/").rsplit(":", 1)[1])
        assert tcp_listening(proc.pid) == {("0.0.0.0", port)}
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    assert (
        "warning: the lab listens on 0.0.0.0: anyone who can reach this machine can open the "
        "lab's page, start runs (up to 2 at once), change their gains and download their bags"
    ) in err, err


@pytest.fixture(scope="module")
def browser() -> Iterator:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=chromium_path(), headless=True)
        yield b
        b.close()


@pytest.fixture
def page(browser, lab):
    url, _ = lab
    context = browser.new_context(viewport={"width": 1280, "height": 1000})
    p = context.new_page()
    p.goto(url)
    p.wait_for_selector("body[data-ready='1']")
    yield p
    context.close()


def _run(page) -> None:
    page.click("#run")
    page.wait_for_function(
        "['done', 'failed', 'refused'].includes(document.body.dataset.runStatus)",
        timeout=RUN_TIMEOUT,
    )
    assert page.get_attribute("body", "data-run-status") == "done", page.inner_text("#status")


def _plot(page, plot: str, series: int) -> list[float]:
    return page.evaluate(f"state.plots['{plot}'].u.data[{series}].filter(v => v !== null)")


def test_turning_ki_changes_the_plotted_response(page, tmp_path) -> None:
    """Fig 10 by hand: PID speed step, k_i 100 then 800 with the slider; the plotted speed
    overshoots more with the larger k_i, and both runs stay in the history overlay."""
    page.select_option("#scenario", "pid_speed_ki_sweep.yaml")
    _run(page)
    omega_100 = _plot(page, "omega", 1)
    assert len(omega_100) > 100
    slider = page.locator(".gain[data-name='ki'] input[type=range]")
    slider.fill("800")
    slider.dispatch_event("change")
    page.wait_for_function("state.gains.ki === 800")
    _run(page)
    omega_800 = _plot(page, "omega", 1)
    assert max(omega_800) > max(omega_100) + 0.1, (max(omega_100), max(omega_800))
    overlay = _plot(page, "omega", 3)  # the previous run, drawn under the current one
    assert max(overlay) == pytest.approx(max(omega_100))
    assert page.locator("#metrics-table").is_visible()
    assert page.get_attribute("#download-csv", "href").endswith("/run.csv")
    page.wait_for_function("document.getElementById('graph').naturalWidth > 0")
    page.evaluate("window.scrollTo(0, 0)")
    update = os.environ.get("SERVO_SIM_UPDATE_SCREENSHOT") == "1"
    shot = SCREENSHOT if update else tmp_path / "lab.png"
    page.screenshot(path=str(shot))
    assert shot.stat().st_size > 10_000  # a rendered page, not an empty one


@pytest.mark.parametrize(
    ("scenario", "name", "value"),
    [("pid_speed_ki_sweep.yaml", "ki", -1.0), ("smc_general.yaml", "c", 0.0)],
)
def test_an_invalid_gain_is_refused_with_the_nodes_message(page, scenario, name, value) -> None:
    """Out of the declared range (rclpy's words) or against the law's rules (GainError): the
    field is marked, the message is the node's, and Run is disabled."""
    page.select_option("#scenario", scenario)
    field = page.locator(f".gain[data-name='{name}'] input[type=text]")
    field.fill(str(value))
    field.dispatch_event("change")
    message = page.locator(f".gain[data-name='{name}'] .message.error")
    message.wait_for()
    kind = page.input_value("#kind")
    assert message.inner_text() == check_gain(kind, {}, name, value)
    assert page.is_disabled("#run")


def _refuse(page, name: str, value: str) -> None:
    """Type a refused value for gain ``name`` and wait for the node's message."""
    field = page.locator(f".gain[data-name='{name}'] input[type=text]")
    field.fill(value)
    field.dispatch_event("change")
    page.locator(f".gain[data-name='{name}'] .message.error").wait_for()


@pytest.mark.parametrize("change", ["scenario", "controller"])
def test_run_says_why_it_is_disabled_and_a_new_form_enables_it(page, tmp_path, change) -> None:
    """A refused gain disables Run and says so (visible text and the button's tooltip); a
    change of scenario or controller renders a new form, which is valid, so Run is enabled
    again and the reason gone (it stayed disabled for good, without a word, before)."""
    page.select_option("#scenario", "pid_speed_ki_sweep.yaml")
    _refuse(page, "ki", "-1")
    assert page.is_disabled("#run")
    reason = "Run is disabled: refused gain: ki"
    assert page.inner_text("#run-reason") == reason
    assert page.get_attribute("#run", "title") == reason
    page.screenshot(path=str(tmp_path / "run-disabled.png"), full_page=True)
    if change == "scenario":
        page.select_option("#scenario", "smc_general.yaml")
    else:
        page.select_option("#kind", "smc")
    page.wait_for_function("document.body.dataset.runBlocked === '0'")
    assert page.is_enabled("#run")
    assert page.inner_text("#run-reason") == ""
    assert not page.locator(".gain.invalid").count()
    # The new form's own refusals and fixes still count: refused, then accepted again.
    _refuse(page, "c", "0")
    assert page.inner_text("#run-reason") == "Run is disabled: refused gain: c"
    field = page.locator(".gain[data-name='c'] input[type=text]")
    field.fill("1.5")
    field.dispatch_event("change")
    page.wait_for_function("document.body.dataset.runBlocked === '0'")
    page.fill("#duration", "-1")
    page.dispatch_event("#duration", "input")
    assert page.inner_text("#run-reason") == "Run is disabled: the duration must be a number > 0"
    page.fill("#duration", "0.2")
    page.dispatch_event("#duration", "input")
    assert page.is_enabled("#run")
    _run(page)


def test_the_bond_graph_picture_and_equations_are_shown(page) -> None:
    page.select_option("#scenario", "arsmc_motor.yaml")
    page.wait_for_function("document.getElementById('graph').naturalWidth > 200")
    page.wait_for_function("document.getElementById('equations').textContent.includes('=')")


def _image_bytes(page, selector: str) -> bytes:
    """The PNG the page shows in ``selector`` (fetched from the lab by its own URL)."""
    page.wait_for_function(f"document.querySelector('{selector}').naturalWidth > 200")
    return page.request.get(page.eval_on_selector(selector, "e => e.src")).body()


def _rendered(model_file: str, tmp: Path) -> bytes:
    """``servo-sim graph --block-diagram`` of ``model_file``, drawn here independently."""
    from motor_sim.bondgraph import load_model
    from motor_sim.bondgraph.block_diagram import render_block_diagram

    png = tmp / f"{Path(model_file).stem}-expected.png"
    render_block_diagram(load_model(model_file), png)
    return png.read_bytes()


def test_the_block_diagram_of_the_current_model_is_shown(page, tmp_path) -> None:
    """The page shows the block diagram derived from the causal strokes of the scenario's
    plant (the DC motor, then the general inertia model): byte for byte what
    ``servo-sim graph --block-diagram`` draws, and a different picture for the other model."""
    models = config_dir() / "models"
    page.select_option("#scenario", "pid_speed_ki_sweep.yaml")
    motor = _image_bytes(page, "#block-diagram")
    assert motor == _rendered(str(models / "dc_motor.yaml"), tmp_path)
    page.select_option("#scenario", "smc_general.yaml")
    page.wait_for_function("document.getElementById('block-diagram').src.includes('inertia')")
    inertia = _image_bytes(page, "#block-diagram")
    assert inertia == _rendered(str(models / "inertia.yaml"), tmp_path)
    assert inertia != motor
    assert page.locator("#controller-model").is_hidden()


@pytest.mark.parametrize("mode", ["in-process", "ros"])
def test_a_bond_graph_controller_run_plots(page, mode) -> None:
    """The op-amp PID bond graph (Fig 8) as the controller, in-process and through ROS: its
    model's pictures are shown, the run plots the speed step answering the 1 rad/s
    reference, and its signals are the model's outputs."""
    page.select_option("#scenario", "pid_speed_bond_graph.yaml")
    assert page.input_value("#kind") == "bond_graph"
    assert page.input_value(".gain[data-name='model_file'] input").endswith("pid_opamp.yaml")
    assert page.locator("#controller-model").is_visible()
    _image_bytes(page, "#controller-block-diagram")
    page.check(f"input[name=mode][value={mode}]")
    _run(page)
    omega = _plot(page, "omega", 1)
    reference = _plot(page, "omega", 2)
    assert len(omega) > 250 and set(reference) == {1.0}
    assert omega[0] == 0.0 and 0.5 < max(omega) < 1.5, (omega[0], max(omega))


def test_ctrl_c_stops_the_lab_and_its_ros_run_with_no_orphan(browser, tmp_path) -> None:
    """A ROS run started from the page, then Ctrl-C on the lab: it exits 0, every node
    process it had started is gone and its port accepts no connection any more."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "servo_sim.cli", "lab", "--port", "0", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    line = ""
    deadline = time.monotonic() + START_TIMEOUT
    while "http://" not in line:
        assert time.monotonic() < deadline and proc.poll() is None, "lab did not start"
        line = proc.stdout.readline()
    context = browser.new_context()
    page = context.new_page()
    try:
        page.goto(line.split()[3])
        page.wait_for_selector("body[data-ready='1']")
        page.select_option("#scenario", "arsmc_motor.yaml")
        page.check("input[name=mode][value=ros]")
        page.click("#run")
        deadline = time.monotonic() + START_TIMEOUT
        while len(_children(proc.pid)) < 4:
            assert time.monotonic() < deadline, "the ROS run started no nodes"
            time.sleep(0.1)
        nodes = _children(proc.pid)
    finally:
        context.close()
        proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=STOP_TIMEOUT) == 0, proc.stderr.read()
    alive = [p for p in nodes if Path(f"/proc/{p}").exists()]
    assert not alive, f"orphan processes after Ctrl-C: {alive}"
    with socket.socket() as s:
        port = int(line.split()[3].rstrip("/").rsplit(":", 1)[1])
        assert s.connect_ex(("127.0.0.1", port)) != 0, f"port {port} still accepts connections"


def _post(url: str, payload: dict) -> dict:
    """POST ``payload`` as JSON to the lab; its JSON answer."""
    import json
    import urllib.request

    request = urllib.request.Request(
        url, json.dumps(payload).encode(), {"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(request, timeout=60) as answer:
        return json.loads(answer.read())


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_sigterm_and_sighup_stop_the_lab_and_its_ros_run_with_no_orphan(
    tmp_path, sig, code
) -> None:
    """What ``timeout``, systemd or a closed terminal send: the lab stops its ROS run as on
    Ctrl-C (the run ends ``stopped`` with its run.json, its bag readable), exits 128 + the
    signal, and leaves no node process and no listening port (SIGHUP killed it at once, its
    nodes orphaned, before)."""
    from rosbags.highlevel import AnyReader

    url, proc = _start_lab(tmp_path)
    try:
        started = _post(
            f"{url.rstrip('/')}/api/runs",
            {"scenario": "arsmc_motor.yaml", "mode": "ros", "duration": 600.0},
        )
        deadline = time.monotonic() + START_TIMEOUT
        while len(_children(proc.pid)) < 4:
            assert time.monotonic() < deadline, "the ROS run started no nodes"
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.1)
        nodes = _children(proc.pid)
    finally:
        proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=STOP_TIMEOUT)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(f"servo-sim lab still running {STOP_TIMEOUT:g} s after {sig.name}")
    assert proc.returncode == code, err
    assert f"servo-sim lab: stopped by {sig.name}" in out, out
    assert "servo-sim lab: stopping 1 run(s)" in err, err
    alive = [p for p in nodes if Path(f"/proc/{p}").exists()]
    assert not alive, f"orphan processes after {sig.name}: {alive}"
    port = int(url.rstrip("/").rsplit(":", 1)[1])
    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", port)) != 0, f"port {port} still accepts connections"
    (run_dir,) = [
        p for p in tmp_path.iterdir() if p.name.endswith(f"{started['id']:03d}-arsmc_motor")
    ]
    assert (run_dir / "run.json").is_file(), sorted(p.name for p in run_dir.iterdir())
    with AnyReader([run_dir / "bag"]) as reader:
        assert reader.message_count > 0


def _surface_slopes(bag_zip: bytes, tmp: Path) -> list[tuple[float, float]]:
    """(t, c) of every step of the downloaded bag, c recomputed from the recorded signals:
    ``s = c e + e'`` on /smc_controller/signals gives ``c = (s - e') / e``."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    archive = tmp / "bag.zip"
    archive.write_bytes(bag_zip)
    shutil.unpack_archive(archive, tmp / "unpacked")
    (mcap_file,) = (tmp / "unpacked").rglob("*.mcap")
    out = []
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, msg in reader.iter_decoded_messages(topics=["/smc_controller/signals"]):
            v = dict(zip(msg.name, msg.position, strict=True))
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            if abs(v["error"]) > 1e-3:
                out.append((t, (v["sliding_surface"] - v["error_rate"]) / v["error"]))
    return out


def test_a_slider_during_a_ros_run_sets_the_nodes_parameter_and_the_bag_shows_it(
    page, tmp_path
) -> None:
    """Through ROS, a gain change is ``servo-sim param set`` on the running node: accepted
    with its line, an out-of-range one refused with the node's reason, the run completes; in
    the downloaded bag the sliding surface's slope recomputed from the recorded e, e', s is
    the old c up to a step of the run and the new one from that step to the end (the refused
    value left no trace)."""
    page.select_option("#scenario", "smc_general.yaml")
    page.fill("#duration", "10")  # long enough that the change lands mid-run on a loaded machine
    page.check("input[name=mode][value=ros]")
    page.click("#run")
    page.wait_for_function("state.current && state.current.rows.length > 50", timeout=RUN_TIMEOUT)
    field = page.locator(".gain[data-name='c'] input[type=text]")
    message = page.locator(".gain[data-name='c'] .message")
    field.fill("2")
    field.dispatch_event("change")
    page.wait_for_function(
        "(m => m.textContent.startsWith('set') || m.classList.contains('error'))"
        "(document.querySelector(\".gain[data-name='c'] .message\"))",
        timeout=RUN_TIMEOUT,
    )
    assert message.inner_text() == "set smc_controller c = 2.0"
    field.fill("-1")
    field.dispatch_event("change")
    page.locator(".gain[data-name='c'] .message.error").wait_for()
    reason = check_gain("smc", {}, "c", -1.0)
    assert message.inner_text() == f"smc_controller rejected c = -1.0: {reason}"
    page.wait_for_function(
        "['done', 'failed'].includes(document.body.dataset.runStatus)", timeout=RUN_TIMEOUT
    )
    assert page.get_attribute("body", "data-run-status") == "done", page.inner_text("#status")
    bag_zip = page.request.get(page.eval_on_selector("#download-bag", "e => e.href")).body()
    slopes = _surface_slopes(bag_zip, tmp_path)
    changed = [k for k, (_, c) in enumerate(slopes) if abs(c - 2.0) < 1e-6]
    assert changed, "no step of the bag ran with c = 2"
    switch = changed[0]
    assert switch > 0 and slopes[switch][0] > 0.05, slopes[switch]
    assert all(abs(c - 0.5) < 1e-6 for _, c in slopes[:switch]), "c before the change"
    assert changed == list(range(switch, len(slopes))), "c from the change to the end"
