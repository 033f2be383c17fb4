"""armpose.report: the clinician's HTML page, rendered by a real browser.

Headless Chromium (Debian's `chromium`, no display needed) loads the page over the DevTools
protocol; the test watches every network request, console message and exception, checks the
figures decoded, and takes a screenshot that must not be blank. A control page with an
external image and a console error shows the watching works. Screenshots are kept in
build/test-screenshots/."""
import base64
import io
import json
import os
import pathlib
import re
import shutil
import subprocess
import time
import urllib.request

import numpy as np
import pytest

from armpose import session as session_io, simulate

REPO = pathlib.Path(__file__).resolve().parents[2]
SCREENSHOTS = REPO / 'build' / 'test-screenshots'
CHROMIUM = shutil.which('chromium') or shutil.which('chromium-browser')
ENV = dict(os.environ, PYTHONPATH=str(REPO / 'scripts'))


@pytest.fixture(scope='module')
def page(tmp_path_factory, armpose_sim):
    directory = tmp_path_factory.mktemp('report')
    # A slipped band raises the model-mismatch flag: the timeline then has something on it.
    columns = simulate.simulate('fast', 8.0, 5, slip_time=4.0, slip_rotation=(0.0, 0.0, 8.0))
    session = directory / 'session.csv'
    session_io.write_session(session, columns, columns.comments)
    posture = directory / 'posture.csv'
    subprocess.run([str(armpose_sim), '--input', str(session), '--output', str(posture),
                    '--quiet'], check=True)
    output = directory / 'report.html'
    run = subprocess.run([str(REPO / '.venv/bin/python'), '-m', 'armpose.report', str(session),
                          str(posture), '--output', str(output), '--side', 'left'],
                         capture_output=True, text=True, env=ENV, check=True)
    assert 'report:' in run.stdout
    return output


def test_page_is_self_contained(page):
    text = page.read_text(encoding='utf-8')
    assert text.startswith('<!DOCTYPE html>')
    for heading in ('Patient and calibration', 'Clinical angles over time', 'Range of motion',
                    'Flags timeline', 'Data quality'):
        assert heading in text
    # Every src/href is a data URI; nothing points outside the page.
    references = re.findall(r'(?:src|href)\s*=\s*"([^"]*)"', text)
    assert references and all(r.startswith('data:') for r in references)
    assert not re.search(r'url\(|@import|https?://', text)
    assert text.count('<img class="figure"') == 2
    for name in ('elv_angle', 'shoulder_elv', 'elbow_flexion', 'pro_sup', 'deviation'):
        assert f'<code>{name}</code>' in text


class DevTools:
    """A minimal Chrome DevTools Protocol client over the websockets package."""

    def __init__(self, url):
        from websockets.sync.client import connect
        self.connection = connect(url, max_size=64 * 1024 * 1024, open_timeout=10)
        self.ws = self.connection.__enter__()
        self.next_id = 0
        self.events = []

    def call(self, method, **params):
        self.next_id += 1
        ident = self.next_id
        self.ws.send(json.dumps({'id': ident, 'method': method, 'params': params}))
        while True:
            message = json.loads(self.ws.recv(timeout=30))
            if message.get('id') == ident:
                if 'error' in message:
                    raise RuntimeError(f'{method}: {message["error"]}')
                return message.get('result', {})
            self.events.append(message)

    def wait_for(self, method, timeout=30):
        deadline = time.monotonic() + timeout
        for event in self.events:
            if event.get('method') == method:
                return event
        while time.monotonic() < deadline:
            message = json.loads(self.ws.recv(timeout=max(0.1, deadline - time.monotonic())))
            self.events.append(message)
            if message.get('method') == method:
                return message
        raise TimeoutError(method)

    def close(self):
        self.connection.__exit__(None, None, None)


@pytest.fixture(scope='module')
def browser(tmp_path_factory):
    if CHROMIUM is None:
        pytest.fail('chromium is not installed (scripts/apt-packages.txt lists it)')
    profile = tmp_path_factory.mktemp('chromium-profile')
    process = subprocess.Popen(
        [CHROMIUM, '--headless', '--no-sandbox', '--disable-gpu', '--no-first-run',
         '--no-default-browser-check', '--disable-extensions', '--disable-background-networking',
         '--disable-component-update', '--disable-sync', '--remote-debugging-port=0',
         '--remote-allow-origins=*', f'--user-data-dir={profile}', 'about:blank'],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        port = None
        deadline = time.monotonic() + 30
        while port is None and time.monotonic() < deadline:
            line = process.stderr.readline()
            match = re.search(r'DevTools listening on ws://[^:]+:(\d+)/', line)
            if match:
                port = int(match.group(1))
        assert port, 'chromium did not start its DevTools endpoint'
        yield port
    finally:
        process.terminate()
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()


def render(port, url, screenshot_path, width=1200, height=900):
    """Loads url in a new tab; returns what the browser saw and writes a screenshot."""
    request = urllib.request.Request(f'http://127.0.0.1:{port}/json/new?about:blank',
                                     method='PUT')
    with urllib.request.urlopen(request, timeout=10) as response:
        target = json.load(response)
    tools = DevTools(target['webSocketDebuggerUrl'])
    try:
        for domain in ('Page', 'Runtime', 'Log', 'Network'):
            tools.call(f'{domain}.enable')
        tools.call('Emulation.setDeviceMetricsOverride', width=width, height=height,
                   deviceScaleFactor=1, mobile=False)
        tools.call('Page.navigate', url=url)
        tools.wait_for('Page.loadEventFired')
        time.sleep(0.3)
        figures = tools.call('Runtime.evaluate', returnByValue=True, expression=(
            'Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.naturalHeight])'
        ))['result']['value']
        text = tools.call('Runtime.evaluate', returnByValue=True,
                          expression='document.body.innerText')['result']['value']
        shot = tools.call('Page.captureScreenshot', format='png', captureBeyondViewport=True)
        data = base64.b64decode(shot['data'])
        screenshot_path.parent.mkdir(parents=True, exist_ok=True)
        screenshot_path.write_bytes(data)
        # Drain what arrived during the screenshot.
        tools.call('Runtime.evaluate', expression='1')
    finally:
        tools.close()
    events = tools.events
    requests = [e['params']['request']['url'] for e in events
                if e.get('method') == 'Network.requestWillBeSent']
    errors = [e for e in events if e.get('method') == 'Runtime.exceptionThrown'
              or (e.get('method') == 'Runtime.consoleAPICalled'
                  and e['params'].get('type') in ('error', 'assert'))
              or (e.get('method') == 'Log.entryAdded'
                  and e['params']['entry'].get('level') == 'error')]
    return {'requests': requests, 'errors': errors, 'figures': figures, 'text': text,
            'png': data}


def _pixels(png):
    from matplotlib import image
    return image.imread(io.BytesIO(png))


def test_renders_in_chromium(page, browser):
    seen = render(browser, page.as_uri(), SCREENSHOTS / 'report.png')
    print(f'screenshot: {SCREENSHOTS / "report.png"}')
    assert seen['errors'] == []
    external = [u for u in seen['requests'] if not u.startswith(('file:', 'data:'))]
    assert external == []
    assert seen['requests'] and seen['requests'][0].startswith('file:')
    assert len(seen['figures']) == 2
    for complete, width, height in seen['figures']:
        assert complete and width > 500 and height > 200
    for heading in ('Range of motion', 'Flags timeline', 'Data quality', 'slip / model mismatch'):
        assert heading in seen['text']
    pixels = _pixels(seen['png'])
    assert pixels.shape[0] > 2000 and pixels.shape[1] > 1100       # the whole page
    ink = np.mean(np.any(pixels[..., :3] < 0.9, axis=-1))
    assert ink > 0.02, f'page looks blank ({ink:.3f} of the pixels drawn)'
    # Colour: the figures' blue estimate lines are there.
    blue = np.mean((pixels[..., 2] > 0.5) & (pixels[..., 0] < 0.4))
    assert blue > 0.001


def test_the_watch_sees_requests_and_errors(tmp_path, browser):
    """A control page: an external image and a console error must both be caught."""
    control = tmp_path / 'control.html'
    control.write_text('<!DOCTYPE html><html><body><p>control</p>'
                       '<img src="http://127.0.0.1:9/missing.png">'
                       '<script>console.error("control error")</script></body></html>')
    seen = render(browser, control.as_uri(), tmp_path / 'control.png')
    assert any(u.startswith('http://127.0.0.1:9/') for u in seen['requests'])
    assert seen['errors']


def test_calibration_summary(page, tmp_path):
    """With a calibration file the patient section shows its geometry and verdict."""
    from armpose import report
    directory = page.parent
    calibration = tmp_path / 'cal.json'
    calibration.write_text(json.dumps({
        'upper_arm_m': 0.3012, 'forearm_m': 0.2688, 'shoulder_m': [0.021, -0.034, 0.005],
        'uncertainty': {'upper_arm_m': 0.0002, 'forearm_m': 0.0003},
        'quality': {'verdict': 'good', 'reasons': []}, 'samples_used': 59000,
        'side': 'left', 'thorax_yaw_deg': 15.0}))
    text, found = report.build(directory / 'session.csv', directory / 'posture.csv',
                               calibration)
    assert found['settings'] == {'side': 'left', 'thorax_yaw_deg': 15.0}
    for expected in ('301.2 mm', '268.8 mm', '21.0, -34.0, 5.0 mm', 'good', '59000',
                     '15 deg'):
        assert expected in text, expected
