"""Watching a search live: each generation's curves and best walker streamed to a Rerun viewer.

``LiveSearch(address)`` connects its own ``RecordingStream`` (never rerun's global one) to a
running viewer or server over gRPC; ``watch(task)`` gives the observer that
``kneeexo.optim.cmaes.optimize`` calls after every generation (``kneeexo optimize --live``).
The pipeline's recordings (``record_scenario`` and the others) are files and do not change.

What arrives, per generation ``g`` (sequence timeline ``generation``)::

    /search/best/{generation,so_far}   Scalars: the generation's best objective, the best so far
    /search/median                     Scalars: the generation's median objective
    /search/sigma                      Scalars: CMA-ES step size [stds]
    /search/fall_rate                  Scalars: share of the generation's gaits that fell
    /status                            TextDocument: these numbers in words

and, when the best so far improved (and at the first generation), the best walker so far:
its gait simulated again from the start with recording (``replay_hz``, 60 Hz, for the first
``replay_s``, 5 s, of the task's duration) and drawn by ``kneeexo.recording.walker`` under
``/walker`` (the scenario recording's entity tree) with ``/walker/label`` above the head. Those
rows carry two timelines: ``walk_time`` [s] (play it to watch the walker) and ``generation``
(the generation it was found by, so that the generation timeline shows where the best walker
ended up). A replay that falls is held in its last pose up to ``replay_s``: on ``walk_time``
the newest replay then covers every instant, and no older, longer walk shows through.

A replay happens only on an improvement, and at most once every ``replay_every_s`` (10 s) of
wall time; an improvement not drawn yet is drawn at the next chance or at ``close``, so the
view ends on the search's final best. The search itself is unchanged: the observer runs
between generations, draws no random numbers, and gives the same numbers with or without a
viewer (tests/test_live.py).

Measured (this machine, 2 cores; the shipped normal gait, 10 s task, a local ``rerun --save``
server): a generation's curves take 2.3 ms; a 5 s replay at 60 Hz (301 frames) takes 0.11 s
(the simulation, the drawing and the send) and 0.54 MB in the viewer. A generation of the
default config (popsize 17, 2 workers) takes about 1.1 s, so replaying on every improvement
could cost up to 10 % of the time and 1.9 GB of viewer memory an hour; the 10 s spacing caps
that at 1 % and 0.2 GB an hour.

Errors: no viewer at the address when connecting is a ``LiveViewerError`` naming it, raised
before any evaluation (someone who asked to watch wants to know at once, not after a night of
unseen optimization). A viewer lost mid-run (closed, network) is a warning, once, and the
search goes on unwatched: its results matter more than the view.
"""

from __future__ import annotations

import logging
import socket
import time
import uuid
from urllib.parse import urlsplit

import numpy as np
import rerun as rr

from kneeexo.optim.cmaes import OnGeneration
from kneeexo.optim.objective import GaitTask, run_gait
from kneeexo.recording.blueprint import live_blueprint
from kneeexo.recording.rrd import APPLICATION_ID, _Stream, time_column
from kneeexo.recording.walker import log_walker, walker_frames

__all__ = [
    "CURVES",
    "DEFAULT_ADDRESS",
    "PANELS",
    "LiveSearch",
    "LiveViewerError",
    "viewer_url",
]

DEFAULT_ADDRESS = "rerun+http://127.0.0.1:9876/proxy"  # a local `rerun` viewer's own server
# entity -> (telemetry key, series name, colour)
CURVES = {
    "/search/best/generation": ("best", "best of the generation", (120, 160, 255)),
    "/search/best/so_far": ("best_so_far", "best so far", (255, 140, 0)),
    "/search/median": ("median", "median", (46, 204, 113)),
    "/search/sigma": ("sigma", "sigma", (241, 196, 15)),
    "/search/fall_rate": ("fall_rate", "fall rate", (231, 76, 60)),
}
PANELS = (("/search/best", "best objective [1]"), ("/search/median", "median objective [1]"),
          ("/search/sigma", "step size sigma [stds]"), ("/search/fall_rate", "fall rate [1]"))
WALK_TIMELINE = "walk_time"
_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")
# the HTTP/2 client connection preface and an empty SETTINGS frame (RFC 9113, 3.4)
_H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
_START_ONE = ("start one first (`rerun` opens a viewer at the default address, "
              "`rerun --serve-grpc` a headless server)")

log = logging.getLogger("kneeexo.recording.live")


class LiveViewerError(ConnectionError):
    """No Rerun viewer or server could be reached at the given address."""


def viewer_url(address: str) -> str:
    """The gRPC URL of ``address``: a URL as given, or a port number of this machine (as
    ``rerun --connect PORT`` reads it)."""
    text = str(address).strip()
    if text.isdigit():
        port = int(text)
        if not 0 < port < 65536:
            raise LiveViewerError(f"{address}: not a port (1-65535)")
        return f"rerun+http://127.0.0.1:{port}/proxy"
    if not text.startswith(_SCHEMES):
        raise LiveViewerError(f"{address}: not a Rerun viewer address (accepted: a port, or a "
                              f"URL {', '.join(s + 'HOST:PORT/proxy' for s in _SCHEMES)})")
    return text


def _refused(url: str, timeout_s: float) -> str:
    """Why no gRPC server answers at ``url``'s host and port ('' when one does, or when the
    URL names no port).

    rerun's client finds a closed port only after about 6 s of retries, and never finds a
    port that accepts connections but does not speak HTTP/2 (its flush then succeeds and its
    disconnect hangs for good, even at interpreter exit). So a plain connection is tried
    first and, without TLS (``rerun+http``), the HTTP/2 preface sent: a gRPC server answers
    with a SETTINGS frame (type 4)."""
    parts = urlsplit(url)
    try:
        port = parts.port
    except ValueError as exc:
        return str(exc)
    if parts.hostname is None or port is None:
        return ""
    try:
        with socket.create_connection((parts.hostname, port), timeout=timeout_s) as conn:
            if parts.scheme != "rerun+http":
                return ""
            conn.settimeout(timeout_s)
            conn.sendall(_H2_PREFACE)
            head = conn.recv(9)
    except TimeoutError:
        return f"no answer within {timeout_s:g} s"
    except OSError as exc:
        return f"{type(exc).__name__}: {exc.strerror or exc}"
    if len(head) < 4 or head[3] != 4:
        return "something listens there but does not answer as a gRPC (HTTP/2) server"
    return ""


class LiveSearch:
    """A connection to a Rerun viewer that shows one search as it runs (module docstring).

    ``address``: a gRPC URL or a port (None: ``DEFAULT_ADDRESS``). ``timeout_s`` bounds the
    wait for the viewer when connecting and after each generation.
    Use as a context manager, or call ``close`` at the end.
    """

    def __init__(self, address: str | None = None, name: str = "kneeexo optimize",
                 replay_s: float = 5.0, replay_hz: float = 60.0, replay_every_s: float = 10.0,
                 timeout_s: float = 10.0) -> None:
        if not replay_s > 0 or not replay_hz > 0 or not replay_every_s >= 0:
            raise ValueError(f"replay_s ({replay_s}) and replay_hz ({replay_hz}) must be > 0, "
                             f"replay_every_s ({replay_every_s}) >= 0")
        self.url = viewer_url(DEFAULT_ADDRESS if address is None else address)
        self.replay_s, self.replay_hz = float(replay_s), float(replay_hz)
        self.replay_every_s, self.timeout_s = float(replay_every_s), float(timeout_s)
        self.replays: list[int] = []  # the generations whose best walker was drawn
        self.lost = False
        self._task: GaitTask | None = None
        self._drawn_f = np.inf
        self._drawn_at = -np.inf  # time.monotonic() of the last replay
        self._pending: tuple[int, np.ndarray, float] | None = None  # an improvement not drawn
        refused = _refused(self.url, self.timeout_s)
        if refused:
            raise LiveViewerError(f"{self.url}: no Rerun viewer or server reachable ({refused})"
                                  f"; {_START_ONE}")
        # a fresh recording id: rerun's default one is per process and would merge two
        # searches of one process in the viewer
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
        self._stream = _Stream(self.rec, None)
        try:
            self.rec.connect_grpc(self.url, default_blueprint=live_blueprint(PANELS))
            self.rec.send_recording_name(name)
            # connecting does not fail on a closed port; the first flush does
            self.rec.flush(timeout_sec=self.timeout_s)
        except RuntimeError as exc:
            raise LiveViewerError(f"{self.url}: no Rerun viewer or server reachable "
                                  f"({' '.join(str(exc).split())}); {_START_ONE}") from None
        log.info("streaming the search to the Rerun viewer at %s", self.url)

    def __enter__(self) -> LiveSearch:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def watch(self, task: GaitTask) -> OnGeneration:
        """The per-generation observer of a search of ``task`` (kneeexo.optim.cmaes)."""
        self._task = task
        self._drawn_f, self._drawn_at, self._pending = np.inf, -np.inf, None
        s = self._stream
        for entity, (_key, label, color) in CURVES.items():
            s.static(entity, rr.SeriesLines(names=label, colors=[color], widths=[1.5]))
        s.static("/walker", rr.ViewCoordinates.RIGHT_HAND_Y_UP)
        reach = 2.0 * min(self.replay_s, task.duration_s) + 1.0  # 2 m/s at most, and a margin
        s.static("/walker/ground", rr.LineStrips3D([[[-1.0, 0.0, 0.0], [reach, 0.0, 0.0]]],
                                                   colors=[(90, 90, 90)], radii=[0.004]))
        s.static("/walker/label", rr.Points3D.from_fields(radii=[0.001], show_labels=True,
                                                          colors=[(255, 255, 255)]))
        return self.on_generation

    def on_generation(self, row: dict[str, float], best_x: np.ndarray) -> None:
        """Stream one generation's curves, and its best walker if the best improved."""
        if self.lost:
            return
        if self._task is None:
            raise RuntimeError("LiveSearch.on_generation before watch(task)")
        g = int(row["generation"])
        at = rr.TimeColumn("generation", sequence=[g])
        for entity, (key, _label, _color) in CURVES.items():
            self._stream.columns(entity, at, rr.Scalars.columns(scalars=[float(row[key])]))
        replay = ""
        # the generation that found it, not a later one that only kept it
        if row["best_so_far"] < (self._drawn_f if self._pending is None else self._pending[2]):
            self._pending = (g, np.array(best_x, float), float(row["best_so_far"]))
        if self._pending is not None and \
                time.monotonic() - self._drawn_at >= self.replay_every_s:
            replay = self._draw_pending()
        drawn = self.replays[-1] if self.replays else "-"
        walker = (f"walker: the best found by generation {drawn}"
                  + (f", {replay}" if replay else "")
                  + (f"; a newer best is drawn within {self.replay_every_s:g} s"
                     if self._pending is not None else ""))
        text = (f"**generation {g}**: best so far {row['best_so_far']:.4g} (this generation "
                f"{row['best']:.4g}, median {row['median']:.4g}), sigma {row['sigma']:.3g}, "
                f"{100 * row['fall_rate']:.0f} % fell\n\n{walker}")
        self._stream.columns("/status", [at, time_column([0.0], WALK_TIMELINE)],
                             rr.TextDocument.columns(text=[text],
                                                     media_type=["text/markdown"]))
        self._flush()

    def close(self) -> None:
        """Draw the final best walker if it is not drawn yet, send what is left and
        disconnect (a lost viewer is not waited for)."""
        if not self.lost:
            if self._pending is not None:
                self._draw_pending()
            self._flush()
        self.rec.disconnect()

    def _draw_pending(self) -> str:
        assert self._pending is not None
        g, x, objective = self._pending
        replay = self._replay(g, x, objective)
        self._drawn_f, self._drawn_at, self._pending = objective, time.monotonic(), None
        self.replays.append(g)
        return replay

    def _flush(self) -> None:
        try:
            self.rec.flush(timeout_sec=self.timeout_s)
        except RuntimeError as exc:
            self.lost = True
            log.warning("%s: lost the Rerun viewer (%s); the search goes on without it",
                        self.url, " ".join(str(exc).split()))

    def _replay(self, generation: int, best_x: np.ndarray, objective: float) -> str:
        """Simulate ``best_x`` again with recording and draw it; returns what it did."""
        task = self._task
        assert task is not None
        # the recording rate must divide the step rate: the nearest rate that does
        every = max(1, round(task.step_hz / self.replay_hz))
        hz = task.step_hz / every
        duration = min(self.replay_s, task.duration_s)
        x = np.clip(np.asarray(best_x, float), task.params.lower, task.params.upper)
        res = run_gait(task, x, record_hz=hz, duration_s=duration)
        rec = res.recording
        n = int(round(duration * task.step_hz)) // every + 1
        hold = np.minimum(np.arange(n), len(rec.time) - 1)  # a fall: its last pose, held
        times = np.arange(n) * every / task.step_hz
        frames = walker_frames(task.model, rec.q[hold])
        index = [time_column(times, WALK_TIMELINE),
                 rr.TimeColumn("generation", sequence=np.full(n, generation))]
        log_walker(self._stream, "/walker", index, frames, rec.activation[hold], rec.grf[hold],
                   rec.leg_state[hold], list(task.model.muscle_names))
        fell = f"FELL at {res.simulated_s:.2f} s" if res.fell else ""
        head = f"gen {generation}: J {objective:.4g}"
        labels = [f"{head}, {fell}" if fell and t >= res.simulated_s else head for t in times]
        self._stream.columns("/walker/label", index, rr.Points3D.columns(
            positions=frames.head + np.array([0.0, 0.25, 0.0]), labels=labels))
        return fell or f"walked {duration:g} s (replayed at {hz:g} Hz)"
