"""The camera node's CAN side: one CameraHeading frame per image on the simulated clock, within
the camera's period, decoded with the project's DBC; refusals go out as 'no heading'; the CLI's
usage errors. docs/camera.md."""

from __future__ import annotations

import math

import can
import numpy as np
import pytest

from lineloc.camera import sources
from lineloc.camera.detect import Status
from lineloc.camera.node import Geometry, HeadingNode, Image, SimClock
from lineloc.cli.main import main
from lineloc.links import can as lcan
from lineloc.sim.omni import Conditions, OmniRenderer

RATE_HZ = 5.0
LATENCY_S = 0.04


def _bus(channel: str) -> tuple[can.BusABC, can.BusABC]:
    tx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    rx = can.Bus(interface="virtual", channel=channel)
    return tx, rx


def test_sim_frames_one_per_image_within_period() -> None:
    images = list(sources.sim_images("paper_room", 2.0, 1, 0, RATE_HZ))
    from lineloc.sim.omni import default_landmark
    from lineloc.sim.worlds import get_world

    tx, rx = _bus("cam17-a")
    node = HeadingNode(tx, Geometry(landmark_xy=default_landmark(get_world("paper_room"))),
                       clock=SimClock(), latency_s=LATENCY_S)
    pubs = list(node.run(images))
    got = [rx.recv(1.0) for _ in pubs]
    tx.shutdown()
    rx.shutdown()
    assert len(pubs) == len(images) >= 9
    for k, (im, p, m) in enumerate(zip(images, pubs, got, strict=True)):
        assert m is not None
        name, sig = lcan.from_message(m)
        assert name == "CameraHeading"
        assert sig["Counter"] == k % 256
        assert sig["SampleAge"] == round(LATENCY_S * 1000)
        assert 0.0 <= p.sent_s - im.capture_s < 1.0 / RATE_HZ  # sent within the camera's period
        assert p.status == Status.OK
        assert abs(sig["Heading"] - p.heading_rad) <= 0.5e-4 + 1e-9
        assert abs(sig["HeadingVar"] - p.var_rad2) <= 0.5e-5 + 1e-12
    sent = [p.sent_s for p in pubs]
    assert np.allclose(np.diff(sent), 1.0 / RATE_HZ, atol=1e-6)


def test_no_landmark_sent_as_no_heading() -> None:
    room = OmniRenderer.for_world("paper_room")
    blind = OmniRenderer(room.world, (50.0, 50.0))
    img = blind.render((1.2, 0.7, 0.0), Conditions())
    node = HeadingNode(None, Geometry(landmark_xy=room.landmark_xy, robot_xy=(1.2, 0.7)))
    p = node.process(Image(0.0, img))
    assert p.status == Status.NO_LANDMARK
    raw = lcan.decode_raw(lcan.ID_CAMERA_HEADING, bytes(p.message.data))
    assert raw["Heading"] == lcan.HEADING_NOT_AVAILABLE_RAW and raw["Quality"] == 0
    assert node.stats.no_landmark == 1


def test_position_uncertainty_adds_variance() -> None:
    room = OmniRenderer.for_world("paper_room")
    img = room.render((1.2, 0.7, 0.4), Conditions(noise_sigma=0.0))
    a = HeadingNode(None, Geometry(landmark_xy=room.landmark_xy, robot_xy=(1.2, 0.7)))
    b = HeadingNode(None, Geometry(landmark_xy=room.landmark_xy, robot_xy=(1.2, 0.7),
                                   pos_cov_m2=(0.01, 0.0, 0.01)))
    pa, pb = a.process(Image(0.0, img)), b.process(Image(0.0, img))
    assert pa.heading_rad == pb.heading_rad and abs(pa.heading_rad - 0.4) < math.radians(0.3)
    d2 = (room.landmark_xy[0] - 1.2) ** 2 + (room.landmark_xy[1] - 0.7) ** 2
    assert pb.var_rad2 - pa.var_rad2 == pytest.approx(0.01 / d2, rel=1e-9)


def test_cli_folder_virtual_bus(tmp_path: object, capsys: pytest.CaptureFixture[str]) -> None:
    import cv2

    room = OmniRenderer.for_world("paper_room")
    folder = tmp_path / "imgs"  # type: ignore[operator]
    folder.mkdir()
    for k in range(3):
        cv2.imwrite(str(folder / f"{k:03d}.png"), room.render((1.2, 0.7, 0.1 * k)))
    rc = main(["camera", "--folder", str(folder), "--landmark", *map(str, room.landmark_xy),
               "--position", "1.2", "0.7", "--no-pace", "-c", "cam17-cli"])
    out = capsys.readouterr().out
    assert rc == 0 and "images 3  headings 3" in out


@pytest.mark.parametrize("argv", [
    ["camera", "--folder", "x", "--no-pace"],  # no geometry
    ["camera", "--folder", "x", "--paper-phi0", "0", "--position", "1", "1"],
    ["camera", "--sim", "paper_room", "--position", "1", "1"],
    ["camera", "--sim", "paper_room", "--rate", "0"],
    ["camera", "--sim", "nowhere"],
])
def test_cli_usage_errors(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_cli_empty_folder_is_runtime_error(tmp_path: object,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["camera", "--folder", str(tmp_path), "--paper-phi0", "0"]) == 1
    assert "no images" in capsys.readouterr().err
