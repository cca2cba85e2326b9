"""`station driver video|still|pantilt --name NAME` and `station sim-rig`: device processes.

Each driver process opens the device its configuration names (a missing one is a one-line
error naming it) and serves it as station process ``driver-NAME``. With a ``[sim]`` section the
same driver code runs on simulated hardware at the lowest layer: the pan/tilt driver talks to
the PTU emulator through a real serial port (a pseudo-terminal that ``station sim-rig``
links at ``HOME/run/sim/ptu``), the still driver speaks PTP to a simulated responder, and the
video driver reads a simulated camera that draws the laser where the emulated unit points it.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import threading
from pathlib import Path

import cv2
import numpy as np
import zmq

from drivers.pantilt import AuxOutput, PanTiltUnit, SerialRelay
from drivers.pantilt_service import PanTiltDevice
from drivers.ptu_protocol import ARCSEC_PER_DEGREE
from drivers.service import DriverService
from drivers.still_camera import StillCamera
from drivers.still_service import StillDevice
from drivers.video import V4l2Source
from drivers.video_service import VideoDevice
from station.config import StationConfig, config_or_default
from station.home import StationHome
from station.stop_signals import on_stop_signals

RENDER_NICENESS = 10  # the simulated still is rendered at this lower priority
RIG_WAIT_S = 30.0  # a simulated camera waits this long for the simulated unit to start
PTU_LIMITS_DEG = ((-158.9, 158.9), (-46.6, 31.0))  # PTU-D46 pan and tilt travel





def driver_kind(kind: str | None, name: str) -> str:
    """The kind given, else the one the station's device name implies."""
    if kind is not None:
        return kind
    implied = {"left": "video", "right": "video", "still": "still", "pantilt": "pantilt"}
    if name not in implied:
        raise ValueError(f"device {name!r}: give its kind (video, still or pantilt)")
    return implied[name]


def process_name(kind: str, name: str) -> str:
    """The station process name of a driver (interfaces.md, "Running station")."""
    return f"driver-{name}"


def ptu_port(config: StationConfig, home: StationHome) -> str:
    return config.pantilt.port or str(home.sim / "ptu")


def video_device(config: StationConfig, home: StationHome, name: str,
                 context: zmq.Context) -> VideoDevice:
    if name not in config.video:
        raise ValueError(f"no video.{name} in the configuration")
    settings = config.video[name]
    if settings.source == "v4l2":
        source = V4l2Source(settings.device, settings.width, settings.height, settings.fps,
                            exposure=settings.exposure, gain=settings.gain,
                            white_balance_k=settings.white_balance_k)
    else:
        from sim.laser import DEFAULT_RIG
        from sim.rig_cameras import video_cameras
        from sim.rig_state import RigStateReader
        from sim.video_source import SimulatedVideoSource

        sim = config.sim
        assert sim is not None  # StationConfig validation
        camera = video_cameras()[0 if name == "left" else 1]
        rig = dataclasses.replace(DEFAULT_RIG, origin=sim.laser_origin_mm)
        # The scene is loaded first, the rig's state opened after (waiting for the simulated
        # unit if it is still starting); frames, which read it, come only later.
        rig_state: list[RigStateReader] = []
        source = SimulatedVideoSource(sim.scene, camera, lambda t: rig_state[0].at(t),
                                      fps=settings.fps, time_scale=sim.time_scale, rig=rig,
                                      seed=0 if name == "left" else 1, start_time=0.0,
                                      name=f"simulated {name} camera")
        rig_state.append(RigStateReader(home.sim / "ptu.state", wait_s=RIG_WAIT_S))
    return VideoDevice(process_name("video", name), name, source,
                       home.endpoint(process_name("video", name), "frames"), context)


def simulated_still_png(config: StationConfig) -> bytes:
    """The simulated still camera's picture of the scene, PNG-encoded."""
    from sim.render import render_still
    from sim.scenes import make_scene

    assert config.sim is not None
    scene = make_scene(config.sim.scene, tuple(config.sim.still_size))
    rgb = render_still(scene).shaded
    bgr = cv2.cvtColor(np.clip(np.round(rgb * 255.0), 0, 255).astype(np.uint8),
                       cv2.COLOR_RGB2BGR)
    ok, data = cv2.imencode(".png", bgr)
    if not ok:
        raise OSError("could not encode the simulated still image")
    return data.tobytes()


def still_device(config: StationConfig) -> StillDevice:
    settings = config.still
    if settings.transport == "usb":
        camera = StillCamera.over_usb(settings.vendor_id, settings.product_id, settings.serial)
    else:
        from sim.ptp_camera import SimulatedPtpCamera

        assert config.sim is not None
        rendered: list[bytes] = []  # rendered while the station starts, waited for at capture

        def render() -> None:  # behind the processes starting with it (Linux: per thread)
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), RENDER_NICENESS)
            rendered.append(simulated_still_png(config))
        renderer = threading.Thread(target=render, name="still render", daemon=True)
        renderer.start()

        def picture() -> bytes:
            renderer.join()
            if not rendered:
                raise OSError("the simulated still image could not be rendered")
            return rendered[0]
        responder = SimulatedPtpCamera(picture,
                                       capture_latency_s=config.sim.still_latency_s,
                                       time_scale=config.sim.time_scale,
                                       image_size=tuple(config.sim.still_size))
        camera = StillCamera(responder.start(), name="simulated still camera")
    camera.open()
    return StillDevice(camera, settings.capture_timeout_s)


def pantilt_device(config: StationConfig, home: StationHome) -> PanTiltDevice:
    settings = config.pantilt
    if settings.laser == "relay":
        laser: AuxOutput | SerialRelay = SerialRelay(settings.relay_port,
                                                     bytes.fromhex(settings.relay_on),
                                                     bytes.fromhex(settings.relay_off))
    else:
        laser = AuxOutput(settings.aux_command)
    unit = PanTiltUnit(ptu_port(config, home), settings.baudrate, laser=laser)
    return PanTiltDevice(unit, settings.laser_lease_s)


def run_driver(kind: str | None, name: str, config_path: Path | None, home: StationHome) -> None:
    """Open the configured device and serve it until SIGTERM/SIGINT or ``shutdown``."""
    logging.basicConfig(level=logging.INFO, format=f"driver-{name}: %(message)s")
    config = config_or_default(config_path)
    context = zmq.Context.instance()
    kind = driver_kind(kind, name)
    if kind == "video":
        device = video_device(config, home, name, context)
    elif kind == "still":
        device = still_device(config)
    else:
        device = pantilt_device(config, home)
    DriverService(process_name(kind, name), home, device, context).run()


def run_sim_rig(config_path: Path | None, home: StationHome,
                ready: threading.Event | None = None, stop: threading.Event | None = None
                ) -> None:
    """Run the emulated pan/tilt unit: its pty linked at HOME/run/sim/ptu and its state shared
    at HOME/run/sim/ptu.state for the simulated cameras, until SIGTERM/SIGINT or ``stop``."""
    from sim.ptu_emulator import PtuEmulator
    from sim.rig_state import RigStateWriter

    config = config_or_default(config_path)
    sim = config.sim
    if sim is None:
        raise ValueError("the configuration has no [sim] section")
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        on_stop_signals(stop.set)
    positions_per_degree = ARCSEC_PER_DEGREE / sim.ptu_resolution_arcsec
    (pan_low, pan_high), (tilt_low, tilt_high) = PTU_LIMITS_DEG
    home.sim.mkdir(parents=True, exist_ok=True)
    with PtuEmulator(time_scale=sim.time_scale, pan_resolution=sim.ptu_resolution_arcsec,
                     tilt_resolution=sim.ptu_resolution_arcsec,
                     pan_limits=(math.ceil(pan_low * positions_per_degree),
                                 math.floor(pan_high * positions_per_degree)),
                     tilt_limits=(math.ceil(tilt_low * positions_per_degree),
                                  math.floor(tilt_high * positions_per_degree)),
                     aux_command=config.pantilt.aux_command) as emulator:
        link = home.sim / "ptu"
        temporary = home.sim / f".ptu.{os.getpid()}"
        temporary.unlink(missing_ok=True)
        temporary.symlink_to(emulator.port)
        os.replace(temporary, link)
        with RigStateWriter(home.sim / "ptu.state", emulator.state):
            if ready is not None:
                ready.set()
            stop.wait()
        link.unlink(missing_ok=True)
