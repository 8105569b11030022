"""The live viewer: sliders that move the assembled chain, served to a browser on this machine.

``rss6 view --live`` serves one page (meshcat's viewer and six sliders) from a small HTTP server bound to
127.0.0.1 (another address only when asked).  Each slider move asks the server for the state: in ``motors``
mode the six motor angles go through forward kinematics (Newton from the last good pose), in ``pose`` mode
the six pose coordinates through inverse kinematics (Eqs. 3-6).  The answer carries the new placements of
every part, the closure residual, the condition number and the margins of the declared joint limits (a violated
limit is named, in red); an unreachable slider position is answered with its reason, shown in red, while the
machine stays at the last reachable state.

The server is the standard library's; the page is :mod:`rss6_pin.viz.page`'s, so the live scene is the
same scene as a static export.  meshcat's own ZeroMQ server is not needed.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlparse

import numpy as np

from rss6_pin.design import Design
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.errors import InvalidInputError, Rss6Error
from rss6_pin.kinematics.jacobian import singularity_measures
from rss6_pin.kinematics.limits import MARGIN_LABELS, JointLimits, PoseLimits, limits_at_pose
from rss6_pin.kinematics.position import home_pose
from rss6_pin.kinematics.rotations import rpy

from . import page
from .scene import MachineParts
from .viewer import build_scene

_MM = 1e-3
#: Slider ranges (low, high, step) per mode: motor angles [deg]; pose offsets from home [mm] and rpy [deg].
SLIDERS = {
    "motors": [(f"θ{i} [deg]", -60.0, 90.0, 0.1) for i in range(1, 7)],
    "pose": [("x [mm]", -80.0, 80.0, 0.1), ("y [mm]", -80.0, 80.0, 0.1), ("z [mm]", -60.0, 170.0, 0.1),
             ("roll [deg]", -30.0, 30.0, 0.1), ("pitch [deg]", -30.0, 30.0, 0.1), ("yaw [deg]", -30.0, 30.0, 0.1)],
}
#: Default port of ``rss6 view --live`` (0 picks a free one).
DEFAULT_PORT = 7010


@dataclass(frozen=True)
class LiveState:
    """The answer to one slider position (what the page shows)."""

    ok: bool
    message: str
    closure_residual_m: float | None
    condition: float | None
    theta_deg: list[float] | None
    commands: list[str]
    limits: PoseLimits | None = None

    def to_json(self) -> dict:
        """The answer the page reads; ``violated`` names each limit whose margin is not positive, in mm or degrees."""
        violated = [] if self.limits is None else [
            f"{label} ({getattr(self.limits.margins, name) * factor:.2f} {unit})"
            for name, label, unit, factor in MARGIN_LABELS if not getattr(self.limits.margins, name) > 0]
        return {"ok": self.ok, "message": self.message, "closure_residual_m": self.closure_residual_m,
                "condition": self.condition, "theta_deg": self.theta_deg, "commands": self.commands,
                "admissible": None if self.limits is None else self.limits.admissible, "violated": violated}


class LiveModel:
    """Solves slider positions into placements of the drawn parts (thread-safe).

    Parameters
    ----------
    design : Design
    mode : {"motors", "pose"}
        Sliders for the six motor angles (FK) or for the six pose coordinates (IK).
    """

    def __init__(self, design: Design, mode: str = "motors") -> None:
        if mode not in SLIDERS:
            raise InvalidInputError("mode", mode, "must be 'motors' or 'pose'")
        self.design, self.mode = design, mode
        self.exact = ExactModel(design)
        self.parts = MachineParts(self.exact)
        self._lock = threading.Lock()
        self._last_pose = home_pose(design)

    def solve(self, values: list[float]) -> LiveState:
        """The state at six slider values (degrees for angles, mm for offsets from home)."""
        values = [float(v) for v in values]
        if len(values) != 6 or not np.all(np.isfinite(values)):
            return LiveState(False, f"six finite slider values are needed, got {values}", None, None, None, [])
        with self._lock:
            try:
                if self.mode == "motors":
                    state = self.exact.assemble_motors(np.radians(values), guess=self._last_pose)
                else:
                    position = home_pose(self.design)[0] + np.asarray(values[:3]) * _MM
                    state = self.exact.assemble(position, rpy(*np.radians(values[3:])))
                condition = float(singularity_measures(self.design, state.position, state.rotation).condition)
                limits = limits_at_pose(self.design, JointLimits(), state.position, state.rotation, state.theta)
            except Rss6Error as exc:
                return LiveState(False, f"not reachable: {exc}", None, None, None, [])
            self._last_pose = (state.position, state.rotation)
            commands = [page.transform_command(f"{page.ROOT}/{part.name}", page.mesh_transform(part.shape, world))
                        for part, world in zip(self.parts.parts, self.parts.placements(state.q), strict=True)]
        return LiveState(True, "", state.closure_position_m, condition if np.isfinite(condition) else None,
                         [float(v) for v in np.degrees(state.theta)], page.encode(commands), limits)

    def page(self, design_label: str) -> str:
        """The live page: the scene at home, the sliders and the script that asks for each new state."""
        exact = self.exact
        scene = build_scene(exact, exact.assemble(*home_pose(self.design)), design_label)
        rows = "".join(
            f'<tr><td>{label}</td><td><input type="range" class="rss6-slider" min="{low}" max="{high}" '
            f'step="{step}" value="0"></td><td class="rss6-value">0</td></tr>'
            for label, low, high, step in SLIDERS[self.mode])
        title = scene.title.replace("rss6 —", "rss6 live —")
        caption = (scene.caption_html.replace(scene.title, title)
                   + f"<p>live: {self.mode} sliders</p><table>{rows}</table>"
                   '<p id="rss6-status">closure residual — ; condition number —</p>')
        return page.page_html(title, caption, scene.commands, _LIVE_SCRIPT)


_LIVE_SCRIPT = """
document.getElementById("rss6-caption").style.pointerEvents = "auto";
const rss6Sliders = Array.from(document.querySelectorAll(".rss6-slider"));
const rss6Status = document.getElementById("rss6-status");
let rss6Pending = false, rss6Again = false;
async function rss6Update() {
  if (rss6Pending) { rss6Again = true; return; }
  rss6Pending = true;
  const values = rss6Sliders.map((s) => s.value).join(",");
  rss6Sliders.forEach((s) => { s.parentElement.nextElementSibling.textContent = s.value; });
  try {
    const answer = await (await fetch("state?values=" + values)).json();
    if (answer.ok) {
      for (const c of answer.commands) {
        viewer.handle_command_bytearray(Uint8Array.from(atob(c), (ch) => ch.charCodeAt(0)));
      }
      rss6Status.className = answer.admissible ? "" : "bad";
      rss6Status.textContent = "closure residual " + (answer.closure_residual_m * 1000).toExponential(2)
        + " mm; condition number " + (answer.condition === null ? "∞" : answer.condition.toFixed(2))
        + "; θ = (" + answer.theta_deg.map((t) => t.toFixed(2)).join(", ") + ")°; "
        + (answer.admissible ? "admissible (every declared limit holds)"
                             : "violates the declared " + answer.violated.join(", "));
    } else {
      rss6Status.className = "bad";
      rss6Status.textContent = answer.message;
    }
  } finally {
    rss6Pending = false;
    if (rss6Again) { rss6Again = false; rss6Update(); }
  }
}
rss6Sliders.forEach((s) => s.addEventListener("input", rss6Update));
rss6Update();
"""


class LiveServer(ThreadingHTTPServer):
    """The HTTP server of the live page (``/``) and of the states (``/state?values=v1,...,v6``).

    Parameters
    ----------
    live : LiveModel
    host : str
        Address to bind (default 127.0.0.1: only this machine can connect).
    port : int
        Port (0: any free port; see :attr:`url`).
    design_label : str
        How the page names the design.
    """

    daemon_threads = True

    def __init__(self, live: LiveModel, host: str = "127.0.0.1", port: int = DEFAULT_PORT,
                 design_label: str = "paper (Table I)") -> None:
        if not 0 <= int(port) <= 65535:
            raise InvalidInputError("port", port, "must be in 0..65535")
        self.live = live
        self.page_bytes = live.page(design_label).encode("utf-8")
        super().__init__((host, int(port)), _Handler)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"


class _Handler(BaseHTTPRequestHandler):
    server: LiveServer

    def do_GET(self) -> None:
        request = urlparse(self.path)
        if request.path == "/":
            self._send(200, "text/html; charset=utf-8", self.server.page_bytes)
        elif request.path == "/state":
            text = parse_qs(request.query).get("values", [""])[0]
            try:
                values = [float(v) for v in text.split(",")]
            except ValueError:
                values = []
            answer = self.server.live.solve(values).to_json()
            self._send(200, "application/json", json.dumps(answer, allow_nan=False).encode("utf-8"))
        else:
            self._send(404, "text/plain", b"not found")

    def _send(self, status: int, kind: str, body: bytes) -> None:
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args) -> None:
        """Quiet: a slider sends many requests."""


def serve(design: Design, mode: str = "motors", host: str = "127.0.0.1", port: int | None = None,
          design_label: str = "paper (Table I)", duration_s: float | None = None,
          announce: Callable[[str], None] | None = None) -> None:
    """Serve the live page until Ctrl-C (or for ``duration_s`` seconds); ``announce`` receives its URL."""
    server = LiveServer(LiveModel(design, mode), host, DEFAULT_PORT if port is None else port, design_label)
    if announce is not None:
        announce(server.url)
    timer = None if duration_s is None else threading.Timer(float(duration_s), server.shutdown)
    if timer is not None:
        timer.start()
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        if timer is not None:
            timer.cancel()
        server.server_close()
