"""Live rerun view of an episode (`activenav run --viz` / `--save run.rrd`) and its still picture.

`RerunLogger` is a `StepHook`: after every step it builds a `Frame` (activenav.app.viz_frame: the
global map window around the scene, the egocentric crop, RGB, depth, and the overlays in map
pixel coordinates) and logs it under these entities, with `rr.set_time("step", sequence=t)`:

    map/image               global map (obstacle / explored / goal objects), PNG, cell coordinates
    map/trajectory, map/agent, map/agent/heading, map/camera/heading, map/camera/frustum
    map/plan/path           the nav policy's current A* path (`path`, or `navigator.path`)
    map/plan/frontiers, map/plan/frontier_centroids, map/plan/target   (FBE: `frontiers`, `target`)
    map/heuristic           the heuristic direction (arrow) and its candidate point
    map/goals               goal positions, labelled found / unfound
    crop/image, crop/agent  the egocentric crop (camera heading up) the camera policy sees
    world/scene, world/goals, world/agent, world/trajectory   3D scene boxes and the body
    world/camera (+ Pinhole), world/camera/rgb, world/camera/depth   frustum, RGB, depth
    metrics/*               explored m2, new area, reward terms, distance to goal, goals found...

The blueprint (sent once) puts the map and the time series on the left, the 3D view, RGB, depth
and crop on the right. `activenav run --serve` keeps the recording in this process and hosts
rerun's web viewer on it (`serve_recording`); docs/viewer.png is that viewer in headless Chromium
(scripts/viewer_screenshot.py). `render_snapshot` draws the same Frame with matplotlib
(docs/run_view.png: `activenav run --snapshot PNG`).
"""

from __future__ import annotations

import logging
import math
import os
import shutil
import socket
import sys
import urllib.parse
from pathlib import Path

import cv2
import numpy as np

from activenav.app.viz_frame import MAP_COLOURS, Frame, FrameBuilder, VizConfig
from activenav.errors import InputError
from activenav.io.atomic import replacing
from activenav.sim.config import GOAL_RGB
from activenav.task.episodes import Episode

log = logging.getLogger(__name__)

APPLICATION_ID = "activenav"

GRPC_PORT = 9876
"""Port of the gRPC server `--serve` hosts the recording on (rerun's default)."""
WEB_VIEWER_PORT = 9090
"""Port of the web viewer `--serve` hosts (rerun's default)."""


def display_available() -> bool:
    """Whether a viewer window can open (macOS / Windows always; elsewhere X11 or Wayland)."""
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def blueprint():
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(name="global map", origin="map"),
                rrb.TimeSeriesView(name="metrics", origin="metrics"),
                row_shares=[3, 2],
            ),
            rrb.Vertical(
                rrb.Spatial3DView(name="world", origin="world"),
                rrb.Horizontal(
                    rrb.Spatial2DView(name="rgb", origin="world/camera", contents="world/camera/rgb"),
                    rrb.Spatial2DView(name="depth", origin="world/camera", contents="world/camera/depth"),
                    rrb.Spatial2DView(name="egocentric crop", origin="crop"),
                ),
                row_shares=[3, 2],
            ),
            column_shares=[1, 1],
        ),
        collapse_panels=True,
    )


def serve_recording(rec, ports: tuple[int, int] = (GRPC_PORT, WEB_VIEWER_PORT)) -> str:
    """Host `rec` in this process (rerun's `--serve`): a gRPC server keeping the whole recording
    for viewers that connect later, and rerun's web viewer pointed at it, on `ports` (gRPC, web);
    the URL to open."""
    import rerun as rr

    grpc_port, web_port = ports
    for port in ports:  # rerun's server only logs a port in use, from its thread
        with socket.socket() as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a listener fails it, TIME_WAIT does not
            try:
                probe.bind(("0.0.0.0", port))
            except OSError as err:
                raise InputError("--serve", f"port {port} is not free ({err.strerror}): stop what serves "
                                            "there (another --serve, a rerun viewer)") from None
    try:
        grpc_url = rec.serve_grpc(grpc_port=grpc_port, default_blueprint=blueprint())
        rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=grpc_url)
    except Exception as err:  # rerun raises its own (Rust) error types, e.g. for a port in use
        raise InputError("--serve", f"cannot serve on ports {grpc_port} / {web_port}: "
                                    f"{str(err).splitlines()[0]}") from None
    return f"http://localhost:{web_port}/?url={urllib.parse.quote(grpc_url, safe='')}"


def open_recording(save: Path | None, spawn: bool, connect: str | None = None, stdout: bool = False,
                   serve: bool = False):
    """A recording stream writing to `save`, a spawned viewer and/or a viewer at the URL `connect`,
    or (alone) to standard output or served to web viewers (`serve_recording`); None when nothing
    is asked."""
    if save is None and not spawn and connect is None and not stdout and not serve:
        return None
    import rerun as rr

    if serve:
        return rr.RecordingStream(APPLICATION_ID)  # its sink is the server `serve_recording` starts
    if stdout:
        rec = rr.RecordingStream(APPLICATION_ID)
        rec.stdout(default_blueprint=blueprint())
        return rec

    if spawn and not display_available():
        if save is None:
            raise InputError("--viz", "no display (DISPLAY / WAYLAND_DISPLAY unset): use --save run.rrd and open it "
                                      "with `rerun run.rrd` where there is one")
        log.warning("--viz: no display found; only writing %s", save)
        spawn = False
    rec = rr.RecordingStream(APPLICATION_ID)
    sinks = []
    if spawn:
        local = Path(sys.executable).with_name("rerun")
        rr.spawn(connect=False, recording=rec, executable_path=str(local) if local.exists() else shutil.which("rerun"))
        sinks.append(rr.GrpcSink())
    if connect is not None:
        sinks.append(rr.GrpcSink(connect))
    if save is not None:
        sinks.append(rr.FileSink(str(save)))
    rec.set_sinks(*sinks, default_blueprint=blueprint())
    return rec


def _encode_png(rgb: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return data.tobytes()


class RerunLogger:
    """StepHook logging every step of one episode (module docstring); keeps the last Frame."""

    flush_timeout_s = 10.0
    """How long `close` waits for the viewer to take the queued data."""

    def __init__(self, recording, episode: Episode, snapshot: Path | None = None, config: VizConfig = VizConfig(),
                 serve: bool = False, serve_ports: tuple[int, int] = (GRPC_PORT, WEB_VIEWER_PORT)):
        self.rec = recording
        self.viewer_url = serve_recording(recording, serve_ports) if serve else None
        """The web viewer's URL when the recording is served (`serve_recording`), else None."""
        self._served = None
        """The served recording after `close`: its server lives as long as the stream."""
        self.episode = episode
        self.snapshot = snapshot
        self.builder = FrameBuilder(episode, config)
        self.last_frame: Frame | None = None

    @classmethod
    def open(cls, episode: Episode, save: Path | None = None, spawn: bool = False, snapshot: Path | None = None,
             connect: str | None = None, stdout: bool = False, serve: bool = False,
             serve_ports: tuple[int, int] = (GRPC_PORT, WEB_VIEWER_PORT)) -> "RerunLogger":
        return cls(open_recording(save, spawn, connect, stdout, serve), episode, snapshot, serve=serve,
                   serve_ports=serve_ports)

    def __call__(self, step_index, task, agent, step) -> None:
        if step_index == 0:
            self.builder.reset(task, agent)
            if self.rec is not None:
                self._log_static(task)
        frame = self.builder.build(step_index, task, agent, step)
        self.last_frame = frame
        if self.rec is not None:
            self._log_frame(frame)

    def close(self) -> None:
        if self.snapshot is not None and self.last_frame is not None:
            render_snapshot(self.last_frame, self.snapshot)
        if self.rec is not None:
            try:
                self.rec.flush(timeout_sec=self.flush_timeout_s)
            except RuntimeError as err:  # a viewer that never came up; the file sink is complete anyway
                log.warning("rerun: %s", str(err).splitlines()[0])
            if self.viewer_url is None:
                self.rec.disconnect()
            else:  # the server lives as long as its recording stream: keep it for the viewers to come
                self._served = self.rec
            self.rec = None

    # ------------------------------------------------------------------ logging
    def _log_static(self, task) -> None:
        import rerun as rr

        rec, world = self.rec, task.world
        boxes = list(world.scene.walls) + list(world.scene.fixtures)
        heights = [world.world_cfg.wall_height_m] * len(world.scene.walls) + [b.height_m for b in world.scene.fixtures]
        if boxes:
            rec.log("world/scene", rr.Boxes3D(
                centers=[(b.cx_m, b.cy_m, h / 2) for b, h in zip(boxes, heights)],
                half_sizes=[(b.half_x_m, b.half_y_m, h / 2) for b, h in zip(boxes, heights)],
                rotation_axis_angles=[rr.RotationAxisAngle(axis=(0, 0, 1), angle=b.yaw_rad) for b in boxes],
                colors=[(150, 150, 150)] * len(world.scene.walls) + [(140, 110, 80)] * len(world.scene.fixtures),
                fill_mode="solid"), static=True)
        body, cam = world.agent_cfg, world.camera_cfg
        rec.log("world/agent/body", rr.Cylinders3D(lengths=[body.height_m], radii=[body.radius_m],
                                                   centers=[(0, 0, body.height_m / 2)], colors=[(255, 200, 0)]),
                static=True)
        focal_px = (cam.width_px / 2) / math.tan(math.radians(cam.hfov_deg) / 2)
        rec.log("world/camera", rr.Pinhole(focal_length=focal_px, width=cam.width_px, height=cam.height_px,
                                           camera_xyz=rr.ViewCoordinates.FLU, image_plane_distance=1.0), static=True)

    def _log_frame(self, f: Frame) -> None:
        import rerun as rr

        rec = self.rec
        rec.set_time("step", sequence=f.step)
        rec.log("map/image", rr.EncodedImage(contents=_encode_png(f.map_rgb), media_type="image/png", draw_order=-10))
        rec.log("map/trajectory", rr.LineStrips2D([f.trajectory_px], colors=[(255, 200, 0)], radii=[0.4]))
        rec.log("map/agent", rr.Points2D([f.agent_px], colors=[(255, 200, 0)], radii=[2.0]))
        rec.log("map/agent/heading", rr.Arrows2D(origins=[f.agent_px], vectors=[f.body_vector_px],
                                                 colors=[(255, 255, 255)], labels=["body"]))
        rec.log("map/camera/heading", rr.Arrows2D(origins=[f.agent_px], vectors=[f.camera_vector_px],
                                                  colors=[(255, 140, 0)], labels=["camera"]))
        rec.log("map/camera/frustum", rr.LineStrips2D([f.frustum_px], colors=[(255, 140, 0)], radii=[0.3]))
        self._optional(rr, "map/plan/path", f.path_px, lambda v: rr.LineStrips2D([v], colors=[(0, 220, 120)], radii=[0.5]))
        self._optional(rr, "map/plan/frontiers", f.frontier_cells_px,
                       lambda v: rr.Points2D(v, colors=[(255, 0, 255)], radii=[0.5]))
        self._optional(rr, "map/plan/frontier_centroids", f.frontier_centroids_px,
                       lambda v: rr.Points2D(v, colors=[(255, 0, 255)], radii=[1.5]))
        self._optional(rr, "map/plan/target", f.target_px,
                       lambda v: rr.Points2D([v], colors=[(255, 0, 255)], radii=[2.5], labels=["target"]))
        if f.heuristic_vector_px is not None:
            rec.log("map/heuristic", rr.Arrows2D(origins=[f.agent_px], vectors=[f.heuristic_vector_px],
                                                 colors=[(0, 200, 255)], labels=[f.heuristic_label]))
        else:
            rec.log("map/heuristic", rr.Clear(recursive=False))
        goal_colours = [tuple(int(255 * c) for c in GOAL_RGB[g.category]) for g in f.goals]
        rec.log("map/goals", rr.Points2D([g.px for g in f.goals], colors=goal_colours,
                                         radii=[3.0 if g.found else 2.0 for g in f.goals],
                                         labels=[g.label for g in f.goals]))
        rec.log("crop/image", rr.EncodedImage(contents=_encode_png(f.crop_rgb), media_type="image/png", draw_order=-10))
        rec.log("crop/agent", rr.Points2D([f.crop_agent_px], colors=[(255, 200, 0)], radii=[1.5]))
        x, y, yaw, cam_yaw = f.pose
        rec.log("world/agent", rr.Transform3D(translation=(x, y, 0.0),
                                              rotation_axis_angle=rr.RotationAxisAngle(axis=(0, 0, 1), angle=yaw)))
        rec.log("world/camera", rr.Transform3D(translation=(x, y, f.camera_height_m),
                                               rotation_axis_angle=rr.RotationAxisAngle(axis=(0, 0, 1), angle=cam_yaw)))
        rec.log("world/trajectory", rr.LineStrips3D([[(px, py, 0.05) for px, py in f.trajectory_xy_m]],
                                                    colors=[(255, 200, 0)], radii=[0.03]))
        rec.log("world/goals", rr.Points3D([(g.xy_m[0], g.xy_m[1], 0.4) for g in f.goals], colors=goal_colours,
                                           radii=[0.15], labels=[g.label for g in f.goals]))
        if f.rgb is not None:
            rec.log("world/camera/rgb", rr.Image(f.rgb).compress(jpeg_quality=self.builder.config.jpeg_quality))
        if f.depth is not None:
            depth_mm = np.round(np.asarray(f.depth, dtype=np.float64) * 1000.0).clip(0, 65535).astype(np.uint16)
            rec.log("world/camera/depth", rr.DepthImage(depth_mm, meter=1000.0))
        for name, value in f.scalars.items():
            rec.log(f"metrics/{name}", rr.Scalars([value]))

    def _optional(self, rr, path: str, value, make) -> None:
        self.rec.log(path, make(value) if value is not None and len(value) else rr.Clear(recursive=False))


def render_snapshot(frame: Frame, path: str | Path, title: str | None = None) -> Path:
    """Draw `frame` as the rerun view would show it: global map with overlays, egocentric crop,
    RGB, depth (matplotlib, Agg). Written atomically as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.4), gridspec_kw={"width_ratios": [1.6, 1, 1, 1]})
    ax = axes[0]
    ax.imshow(frame.map_rgb, interpolation="nearest", extent=(0, frame.map_rgb.shape[1], frame.map_rgb.shape[0], 0))
    traj = np.asarray(frame.trajectory_px)
    ax.plot(traj[:, 0], traj[:, 1], color="#ffc800", lw=1.2, label="trajectory")
    if frame.path_px is not None and len(frame.path_px):
        ax.plot(frame.path_px[:, 0], frame.path_px[:, 1], color="#00dc78", lw=1.5, label="A* path")
    if frame.frontier_cells_px is not None and len(frame.frontier_cells_px):
        ax.scatter(frame.frontier_cells_px[:, 0], frame.frontier_cells_px[:, 1], s=1, color="magenta", label="frontiers")
    if frame.target_px is not None:
        ax.scatter([frame.target_px[0]], [frame.target_px[1]], s=40, marker="x", color="magenta", label="target")
    fr = np.asarray(frame.frustum_px)
    ax.plot(fr[:, 0], fr[:, 1], color="#ff8c00", lw=0.8, label="camera frustum")
    ax_x, ax_y = frame.agent_px
    ax.scatter([ax_x], [ax_y], s=30, color="#ffc800", edgecolors="black", zorder=5, label="agent")
    ax.arrow(ax_x, ax_y, *frame.body_vector_px, color="white", width=0.4, head_width=3, label="body")
    if frame.heuristic_vector_px is not None:
        ax.arrow(ax_x, ax_y, *frame.heuristic_vector_px, color="#00c8ff", width=0.4, head_width=3,
                 label="heuristic direction")
    for g in frame.goals:
        ax.scatter([g.px[0]], [g.px[1]], s=60 if g.found else 30, color=GOAL_RGB[g.category],
                   edgecolors="white" if g.found else "black", marker="o")
        ax.annotate(g.label, g.px, xytext=(4, -4), textcoords="offset points", color="white", fontsize=7)
    ax.set_title("global map (obstacle / explored / goals)")
    ax.legend(fontsize=6, loc="lower right", framealpha=0.6, ncol=2)
    crop_ax = axes[1]
    crop_ax.imshow(frame.crop_rgb, interpolation="nearest")
    crop_ax.scatter([frame.crop_agent_px[0] - 0.5], [frame.crop_agent_px[1] - 0.5], s=20, color="#ffc800")
    crop_ax.set_title("egocentric crop (camera heading up)")
    if frame.rgb is not None:
        axes[2].imshow(frame.rgb)
    axes[2].set_title("RGB")
    if frame.depth is not None:
        im = axes[3].imshow(frame.depth, cmap="viridis")
        fig.colorbar(im, ax=axes[3], fraction=0.046, label="depth (m)")
    axes[3].set_title("depth")
    for a in axes:
        a.set_xticks([])
        a.set_yticks([])
    s = frame.scalars
    fig.suptitle(title or f"step {frame.step}: explored {s.get('explored_m2', 0):.1f} m², "
                          f"goals found {int(s.get('goals_found', 0))}/{len(frame.goals)}, walked {s.get('walked_m', 0):.1f} m")
    fig.tight_layout()
    with replacing(path, ".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


__all__ = ["MAP_COLOURS", "RerunLogger", "blueprint", "display_available", "open_recording", "render_snapshot",
           "serve_recording"]
