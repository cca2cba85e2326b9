"""`station sweep --title T -o BUNDLE`: the sweep orchestrator, run once in the foreground.

It connects to the running driver processes (``driver-left``, ``driver-right``,
``driver-still``, ``driver-pantilt``), executes the configured sweep plan with live stripe
triangulation, and writes a scan bundle: the smoothed cloud coloured from the still image, the
still image, calibration.json and scan.json. ``--dry-run`` lists the plan's steps instead.
Progress events go out on ``orchestrator.status``, and a ``swept`` event when the sweep has
ended (laser off, still captured).
"""

from __future__ import annotations

import argparse
import threading
import uuid
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import zmq

from calibration.calibration_file import load_calibration
from processing.camera import Camera
from processing.errors import InputError
from processing.point_colours import point_colours
from station.bundle_writer import scan_document, write_scan_bundle
from station.config import StationConfig, config_or_default
from station.home import StationHome
from station.messaging.sockets import RequestClient, StatusMonitor, StatusPublisher, open_socket
from station.process_launcher import DRIVERS
from station.sweep_plan import describe, sweep_plan
from station.sweep_recorder import SweepRecorder
from station.sweep_run import RigClients, SweepRun

PNG_MAGIC = b"\x89PNG"


def rig_cameras(config: StationConfig) -> dict[str, Camera]:
    """left, right and still cameras: the calibration file, or the simulated rig's truth."""
    if config.calibration is not None:
        return load_calibration(config.calibration, required=("left", "right", "still"))
    from sim.rig_cameras import video_cameras
    from sim.scenes import make_scene

    assert config.sim is not None
    left, right = video_cameras()
    still = make_scene(config.sim.scene, tuple(config.sim.still_size)).still
    return {"left": left, "right": right, "still": still}


def tilt_range(config: StationConfig, left: Camera) -> tuple[float, float]:
    """The configured tilt range, or on the simulated rig the tilts that cross the page."""
    sweep = config.sweep
    if sweep.tilt_start_deg is not None and sweep.tilt_end_deg is not None:
        return sweep.tilt_start_deg, sweep.tilt_end_deg
    if config.sim is None:
        raise InputError("sweep.tilt_start_deg", "is required for a real rig")
    from sim.laser import stripe_view
    from sim.scenes import make_scene
    from sim.sweep import tilt_range as page_tilts

    view = stripe_view(make_scene(config.sim.scene), left)
    return page_tilts(view.xyz, config.sim.laser_origin_mm, sweep.pan_deg)


def connect(context: zmq.Context, home: StationHome) -> RigClients:
    frames = open_socket(context, zmq.PULL, home.endpoint("driver-left", "frames"), bind=False)
    frames.connect(home.endpoint("driver-right", "frames"))
    frames.rcvhwm = 600

    def client(name: str) -> RequestClient:
        return RequestClient(context, home.endpoint(name, "control"), "orchestrator")

    return RigClients(pantilt=client("driver-pantilt"),
                      cameras={"left": client("driver-left"), "right": client("driver-right")},
                      still=client("driver-still"), frames=frames,
                      monitor=StatusMonitor(context, [home.endpoint(n, "status")
                                                      for n in DRIVERS]),
                      drivers=list(DRIVERS))


def close_rig(rig: RigClients) -> None:
    for client in (rig.pantilt, rig.still, *rig.cameras.values()):
        client.close()
    rig.frames.close()
    rig.monitor.close()


def cloud_colours(points: np.ndarray, still_camera: Camera, still: bytes) -> np.ndarray:
    """The points' colours from the still image."""
    image = cv2.imdecode(np.frombuffer(still, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None or image.ndim != 3:
        raise InputError("driver-still", "the captured still is not a readable colour image")
    colours, _ = point_colours(still_camera, cv2.cvtColor(image[..., :3], cv2.COLOR_BGR2RGB),
                               points)
    return colours


def scan_to_bundle(config: StationConfig, home: StationHome, publisher: StatusPublisher, *,
                   scan_id: str, title: str, output: Path, recording: Path | None = None,
                   abort: threading.Event | None = None, **scan_fields: Any) -> dict[str, Any]:
    """Run one sweep on the running drivers and write its scan bundle to ``output``; setting
    ``abort`` ends the sweep (laser off) with a SweepError."""
    cameras = rig_cameras(config)
    tilts = tilt_range(config, cameras["left"])
    fps = sweep_fps(config)
    rig = connect(zmq.Context.instance(), home)
    recorder = SweepRecorder(recording, cameras) if recording else None
    try:
        run = SweepRun(rig, (cameras["left"], cameras["right"]), fps,
                       progress=lambda data: publisher.event("progress", scan_id=scan_id,
                                                             **data),
                       pair_sink=recorder)
        if abort is not None:
            run.abort = abort
        # The plan is in the devices' own time (the simulated unit and cameras both run
        # time_scale faster), so it uses the cameras' nominal rate.
        result = run.execute(sweep_plan(config.sweep, tilts, config.video["left"].fps))
        if recorder is not None:
            recorder.finish()
    except BaseException:
        if recorder is not None:
            recorder.discard()
        raise
    finally:
        close_rig(rig)
    publisher.event("swept", scan_id=scan_id, points=len(result.smoothed),
                    **result.stats.as_dict())
    points = result.smoothed
    colours = cloud_colours(points, cameras["still"], result.still)
    suffix = ".png" if result.still.startswith(PNG_MAGIC) else ".tif"
    scan = scan_document(scan_id, title, source="sweep", mode=config.sweep.mode,
                         sweep=result.stats.as_dict(),
                         **{k: v for k, v in scan_fields.items() if v is not None})
    bundle = write_scan_bundle(output, scan, cameras, result.still, suffix, points, colours)
    extra = {"recording": str(recording)} if recording else {}
    return {"bundle": str(bundle), "points": len(points), **extra, **result.stats.as_dict()}


def sweep_fps(config: StationConfig) -> float:
    """Frames per second the cameras deliver in real time (the simulated rig runs time_scale
    faster)."""
    return config.video["left"].fps * (config.sim.time_scale if config.sim else 1.0)


def run_sweep(args: argparse.Namespace, home: StationHome) -> dict[str, Any]:
    config = config_or_default(args.config)
    overrides = {k: v for k, v in (("mode", args.mode), ("stripes", args.stripes)) if v}
    if overrides:
        config = config.model_copy(update={"sweep": config.sweep.model_copy(update=overrides)})
    if args.dry_run:
        tilts = tilt_range(config, rig_cameras(config)["left"])
        return {"plan": describe(sweep_plan(config.sweep, tilts, config.video["left"].fps)),
                "tilt_range_deg": list(tilts)}
    if args.output is None:
        raise InputError("--output", "is required unless --dry-run")
    for path in (args.output, args.recording):
        if path is not None and path.exists():
            raise InputError(path, "already exists")
    publisher = StatusPublisher(zmq.Context.instance(), home.endpoint("orchestrator", "status"),
                                "orchestrator")
    publisher.state = "running"
    publisher.start_heartbeats()
    try:
        return scan_to_bundle(config, home, publisher, scan_id=f"scan-{uuid.uuid4().hex[:12]}",
                              title=args.title, output=args.output, recording=args.recording)
    finally:
        publisher.close()
