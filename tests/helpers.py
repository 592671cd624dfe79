"""Helpers shared by the tests: numpy rotations from the documented conventions, tolerance units,
TOML writing, running the ``wmr`` command.  Tests import them from here, never from each other
(tests/test_layers.py checks that)."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from wmr_casadi.simulation.integrators import IntegratorOptions

DEFAULT = IntegratorOptions()                          # rtol 1e-11, atol 1e-12
M = np.diag([-1.0, -1.0, 1.0])                         # Rz(pi), the documented wheel mounting


# --------------------------------------------------------------------------------------------
# numpy rotations, written from the documented conventions only
# --------------------------------------------------------------------------------------------

def Rx(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.moveaxis(np.array([[o, z, z], [z, c, -s], [z, s, c]]), (0, 1), (-2, -1))


def Ry(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.moveaxis(np.array([[c, z, s], [z, o, z], [-s, z, c]]), (0, 1), (-2, -1))


def Rz(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.moveaxis(np.array([[c, -s, z], [s, c, z], [z, z, o]]), (0, 1), (-2, -1))


def rodrigues(w, s):
    """exp([w]_x s)."""
    th = np.linalg.norm(w) * s
    if th == 0:
        return np.eye(3)
    k = w / np.linalg.norm(w)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def vee_skew(A):
    return 0.5 * np.array([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])


# --------------------------------------------------------------------------------------------
# tolerance units: errors compared with what the integrator's error control promises
# --------------------------------------------------------------------------------------------

def tol_unit(traj, opts=DEFAULT):
    """One tolerance unit ``atol + rtol * max|x|`` over a vehicle run's contact coordinates and joints."""
    X = np.concatenate([traj.contact_coords.reshape(len(traj.t), -1), traj.joints], 1)
    return opts.atol + opts.rtol * float(np.max(np.abs(X)))


def tolerance_units(a, b, opts):
    """Largest difference of two runs' states (N, n) in units of atol + rtol * max|y|."""
    return np.max(np.abs(a - b)) / (opts.atol + opts.rtol * np.max(np.abs(a)))


def n_steps(traj) -> int:
    """The integrator steps a run reports (the tests' global error bound is steps x one unit)."""
    steps = traj.stats.get("steps", -1)
    assert steps > 0, "the run must report its integrator steps (used as the global error bound)"
    return steps


def slip_away_from_transfers(traj, margin: int = 3):
    """Largest slip away from transfers (``margin`` samples), where the audit resolves the motion (with
    ``margin`` resolved samples on either side), in units of what the audit can see there: its
    resolution limit (1e-6 of the centre speed) plus its own estimate of the finite-difference error;
    and the share of the samples away from transfers that this covers."""
    a = traj.audit()
    away = np.ones(len(traj.t), bool)
    dt = traj.t[1] - traj.t[0]
    for te in traj.contact_events[:, 0]:
        away[np.abs(traj.t - te) <= (margin + 0.5) * dt] = False
    away[:margin] = away[-margin:] = False          # one-sided stencils at the ends
    ok = a.resolved_mask & away[:, None]            # where the audit resolves the motion, with a margin
    for s in range(1, margin + 1):
        ok[s:] &= a.resolved_mask[:-s]
        ok[:-s] &= a.resolved_mask[s:]
    units = a.slip_speed / (1e-6 * a.centre_speed + a.fd_error)
    return float(np.max(units[ok])), float(ok[away].mean())


# --------------------------------------------------------------------------------------------
# scenario files (the standard library only reads TOML) and the command line
# --------------------------------------------------------------------------------------------

def _fmt(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):  # an inline table
        return "{" + ", ".join(f"{json.dumps(k)} = {_fmt(x)}" for k, x in v.items()) + "}"
    return repr(v)  # floats as Python writes them: nan and inf are TOML too


def dump_toml(data: dict) -> str:
    """TOML text of ``{section: {key: value}}`` (numbers, strings, booleans and lists of them); a
    section that is a list of tables is written as an array of tables (``[[obstacles]]``)."""
    out = []
    for section, table in data.items():
        for t, header in ([(t, f"[[{section}]]") for t in table] if isinstance(table, list)
                          else [(table, f"[{section}]")]):
            out.append(header)
            out += [f"{k} = {_fmt(v)}" for k, v in t.items()]
            out.append("")
    return "\n".join(out)


def write_toml(path: Path, data: dict) -> Path:
    path.write_text(dump_toml(data))
    return path


def run_cli(*args, timeout=300, **kw):
    """``python -m wmr_casadi.apps.cli ARGS`` in a subprocess (figures without a screen)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "wmr_casadi.apps.cli", *map(str, args)], capture_output=True,
                          text=True, env=env, timeout=timeout, **kw)


def assert_one_error_line(proc, code=1):
    """The command failed with ``code`` and one line ``wmr: error: ...`` on stderr, no traceback."""
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("wmr: error: "), proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    return lines[0]


# --------------------------------------------------------------------------------------------
# a page in headless Chromium, driven through the DevTools protocol (a small websocket client,
# no other package): the screenshot, the errors the page logged and every request it made
# --------------------------------------------------------------------------------------------

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def chromium() -> str | None:
    """The path of a Chromium (or Chrome) on the PATH, None if there is none."""
    import shutil
    return next((p for p in map(shutil.which, CHROMIUM_NAMES) if p), None)


class _WebSocket:
    """A text-frame websocket client (RFC 6455), enough for the DevTools protocol."""

    def __init__(self, url: str, timeout: float):
        import base64
        import socket
        import urllib.parse
        u = urllib.parse.urlsplit(url)
        self.sock = socket.create_connection((u.hostname, u.port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET {u.path} HTTP/1.1\r\nHost: {u.hostname}:{u.port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n")
                          .encode())
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            self.buf += self._chunk()
        head, self.buf = self.buf.split(b"\r\n\r\n", 1)
        if b" 101 " not in head.split(b"\r\n")[0]:
            raise ConnectionError(f"websocket handshake refused: {head[:200]!r}")

    def _chunk(self) -> bytes:
        data = self.sock.recv(1 << 16)
        if not data:
            raise ConnectionError("the browser closed the connection")
        return data

    def _take(self, n: int) -> bytes:
        while len(self.buf) < n:
            self.buf += self._chunk()
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def _frame(self, opcode: int, payload: bytes) -> None:
        head = bytes([0x80 | opcode])
        n = len(payload)
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 1 << 16:
            head += bytes([0x80 | 126]) + n.to_bytes(2, "big")
        else:
            head += bytes([0x80 | 127]) + n.to_bytes(8, "big")
        mask = os.urandom(4)
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))

    def send(self, text: str) -> None:
        self._frame(0x1, text.encode())

    def recv(self) -> str:
        parts = []
        while True:
            b0, b1 = self._take(2)
            n = b1 & 0x7F
            if n == 126:
                n = int.from_bytes(self._take(2), "big")
            elif n == 127:
                n = int.from_bytes(self._take(8), "big")
            mask = self._take(4) if b1 & 0x80 else None
            payload = self._take(n)
            if mask:
                payload = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
            opcode = b0 & 0x0F
            if opcode == 0x9:            # ping
                self._frame(0xA, payload)
                continue
            if opcode == 0x8:
                raise ConnectionError("the browser closed the websocket")
            if opcode in (0x0, 0x1, 0x2):
                parts.append(payload)
                if b0 & 0x80:
                    return b"".join(parts).decode()

    def close(self) -> None:
        self.sock.close()


class PageRun:
    """What a page did in the browser: ``screenshot`` (PNG bytes), ``errors`` (uncaught exceptions,
    ``console.error``, error log entries, failed loads), ``requests`` (the URL of every request) and
    ``console`` (every console message and log entry, for a failing test's message)."""

    def __init__(self):
        self.screenshot = b""
        self.errors: list = []
        self.requests: list = []
        self.console: list = []

    def take(self, event: dict) -> None:
        method, p = event.get("method"), event.get("params", {})
        if method == "Runtime.exceptionThrown":
            d = p["exceptionDetails"]
            self.errors.append(f"exception: {d.get('text')} {d.get('exception', {}).get('description', '')}")
        elif method == "Runtime.consoleAPICalled":
            text = " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", []))
            self.console.append(f"console.{p['type']}: {text}")
            if p["type"] in ("error", "assert"):
                self.errors.append(f"console.{p['type']}: {text}")
        elif method == "Log.entryAdded":
            e = p["entry"]
            self.console.append(f"log {e['level']} ({e.get('source')}): {e['text']} {e.get('url', '')}")
            if e["level"] == "error":
                self.errors.append(f"log ({e.get('source')}): {e['text']} {e.get('url', '')}")
        elif method == "Network.requestWillBeSent":
            self.requests.append(p["request"]["url"])
        elif method == "Network.loadingFailed":
            self.errors.append(f"load failed: {p.get('errorText')}")


def render_page(path: Path, width: int = 1100, height: int = 750, timeout: float = 120.0,
                settle: float = 1.5) -> PageRun:
    """Open ``path`` in headless Chromium with the network off, wait until plotly has drawn, screenshot it.

    The network is off twice over: every host name resolves to nothing and every connection goes to a
    proxy that is not there, so a page that needed anything from outside would fail to load it (and
    ``requests`` would list it).  WebGL runs on the CPU (SwiftShader).
    """
    import base64
    import signal
    import tempfile
    import time
    import urllib.request
    exe = chromium()
    if exe is None:
        raise RuntimeError("no chromium on the PATH")
    run = PageRun()
    with tempfile.TemporaryDirectory(prefix="wmr-chromium-") as profile:
        proc = subprocess.Popen(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
             "--use-angle=swiftshader", "--disable-quic", "--no-first-run", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--disable-extensions",
             f"--user-data-dir={profile}", "--remote-debugging-port=0", "--remote-allow-origins=*",
             f"--window-size={width},{height}", "--host-resolver-rules=MAP * ~NOTFOUND",
             "--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=<-loopback>", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        ws = None
        try:
            deadline = time.monotonic() + timeout
            port_file = Path(profile) / "DevToolsActivePort"
            while not port_file.exists() or len(port_file.read_text().splitlines()) < 2:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"chromium did not start (exit status {proc.poll()})")
                time.sleep(0.1)
            port = int(port_file.read_text().splitlines()[0])
            opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
            targets = json.loads(opener.open(f"http://127.0.0.1:{port}/json/list", timeout=30).read())
            page = next(t for t in targets if t.get("type") == "page")
            ws = _WebSocket(page["webSocketDebuggerUrl"], timeout)
            ids = iter(range(1, 1 << 30))
            events: list = []

            def call(method, **params):
                n = next(ids)
                ws.send(json.dumps({"id": n, "method": method, "params": params}))
                while True:
                    msg = json.loads(ws.recv())
                    if msg.get("id") == n:
                        if "error" in msg:
                            raise RuntimeError(f"{method}: {msg['error']}")
                        return msg.get("result", {})
                    events.append(msg)
                    run.take(msg)

            for domain in ("Page", "Runtime", "Log", "Network"):
                call(f"{domain}.enable")
            call("Page.navigate", url=Path(path).resolve().as_uri())
            while not any(e.get("method") == "Page.loadEventFired" for e in events):
                if time.monotonic() > deadline:
                    raise RuntimeError("the page did not finish loading")
                call("Runtime.evaluate", expression="1")
            drawn = ("(() => { const gd = document.querySelector('.js-plotly-plot');"
                     " return !!(gd && gd._fullLayout && document.querySelector('canvas')); })()")
            while not call("Runtime.evaluate", expression=drawn, returnByValue=True)["result"].get("value"):
                if time.monotonic() > deadline:
                    raise RuntimeError("plotly did not draw the page")
                time.sleep(0.2)
            frames = "new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(true))))"
            call("Runtime.evaluate", expression=frames, awaitPromise=True)
            end = time.monotonic() + settle
            while time.monotonic() < end:   # late messages (a WebGL error comes after the first frame)
                call("Runtime.evaluate", expression="1")
                time.sleep(0.1)
            run.screenshot = base64.b64decode(call("Page.captureScreenshot", format="png")["data"])
        finally:
            if ws is not None:
                ws.close()
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
                try:
                    proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
    return run
