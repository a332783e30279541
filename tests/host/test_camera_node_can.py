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


# --- the robot's position from the bus (LocalizerPose / LocalizerPoseCov) ----------------------
def _pose_frames(x: float, y: float, th: float, counter: int, sigma_m: float = 0.01
                 ) -> list[can.Message]:
    p = lcan.to_message("LocalizerPose", {"PoseX": x, "PoseY": y, "PoseTheta": th,
                                          "Counter": counter})
    cov = np.diag([sigma_m ** 2, (2 * sigma_m) ** 2, 1e-4])
    cov[0, 1] = cov[1, 0] = 0.5 * sigma_m * 2 * sigma_m
    c = lcan.to_message("LocalizerPoseCov", lcan.cov_to_signals(cov, counter))
    return [p, c]


def test_bus_pose_pairs_extrapolates_and_ignores_later_frames() -> None:
    from lineloc.camera.buspose import BusPose

    bp = BusPose()
    assert bp.at(1.0) is None
    for k, (t, x) in enumerate(((0.0, 1.0), (0.1, 1.03))):
        for m in _pose_frames(x, 2.0, 0.0, k):
            assert bp.feed(m, t)
    for m in _pose_frames(9.0, 9.0, 0.0, 2):  # arrives after the asked time: not used
        bp.feed(m, 0.3)
    got = bp.at(0.15)
    assert got is not None and got.extrapolated
    assert got.xy == pytest.approx((1.045, 2.0), abs=2e-3)  # 0.3 m/s for 50 ms more
    assert got.cov_xy_m2 is not None
    assert got.cov_xy_m2 == pytest.approx(np.array([[1e-4, 1e-4], [1e-4, 4e-4]]), rel=0.05)
    assert bp.at(0.3).xy == pytest.approx((9.0, 9.0), abs=2e-3)  # type: ignore[union-attr]
    assert bp.at(5.0) is None  # the localizer went quiet: no position
    nox = BusPose(extrapolate=False)
    for m in _pose_frames(1.0, 2.0, 0.0, 0):
        nox.feed(m, 0.0)
    assert nox.at(0.05).xy == pytest.approx((1.0, 2.0), abs=1e-3)  # type: ignore[union-attr]
    # a covariance frame of another cycle (Counter) is not paired
    bad = _pose_frames(1.0, 2.0, 0.0, 7)[1]
    assert not nox.feed(bad, 0.06) and nox.covs_unpaired == 1


def test_node_heading_from_the_bus_position_and_its_covariance() -> None:
    from lineloc.camera.buspose import BusPose
    from lineloc.camera.heading import heading_from_bearing

    room = OmniRenderer.for_world("paper_room")
    img = room.render((1.2, 0.7, 0.4), Conditions(noise_sigma=0.0))
    bp = BusPose()
    node = HeadingNode(None, Geometry(landmark_xy=room.landmark_xy), bus_pose=bp)
    first = node.process(Image(0.05, img))
    assert first.status == Status.NO_POSITION and math.isnan(first.heading_rad)
    assert node.no_position == 1
    raw = lcan.decode_raw(lcan.ID_CAMERA_HEADING, bytes(first.message.data))
    assert raw["Heading"] == lcan.HEADING_NOT_AVAILABLE_RAW and raw["Quality"] == 0
    for m in _pose_frames(1.22, 0.69, 0.4, 3):
        bp.feed(m, 0.1)
    p = node.process(Image(0.12, img))
    assert p.status == Status.OK
    ref = HeadingNode(None, Geometry(landmark_xy=room.landmark_xy, robot_xy=(1.22, 0.69)))
    pr = ref.process(Image(0.12, img))
    assert p.heading_rad == pytest.approx(pr.heading_rad, abs=1e-3)  # the pose's mm LSB
    pos = bp.at(0.12)
    assert pos is not None and pos.cov_xy_m2 is not None
    _, extra = heading_from_bearing(0.0, room.landmark_xy, pos.xy, pos.cov_xy_m2)
    assert p.var_rad2 - pr.var_rad2 == pytest.approx(extra, rel=1e-6)


def test_cli_position_from_bus(tmp_path: object, capsys: pytest.CaptureFixture[str],
                               monkeypatch: pytest.MonkeyPatch) -> None:
    import cv2

    room = OmniRenderer.for_world("paper_room")
    folder = tmp_path / "imgs"  # type: ignore[operator]
    folder.mkdir()
    for k in range(3):
        cv2.imwrite(str(folder / f"{k:03d}.png"), room.render((1.2, 0.7, 0.1 * k)))
    argv = ["camera", "--folder", str(folder), "--landmark", *map(str, room.landmark_xy),
            "--position-from-bus", "--no-pace", "-c", "cam17-bus"]
    assert main(argv) == 0  # nobody sends a pose: every image is 'no heading'
    assert "headings 0" in capsys.readouterr().out

    opened = lcan.open_bus_from_args
    localizer = can.Bus(interface="virtual", channel="cam17-bus")
    rx = can.Bus(interface="virtual", channel="cam17-bus")

    def open_and_send(args: object, **kw: object) -> can.BusABC:
        bus = opened(args, **kw)  # type: ignore[arg-type]
        for m in _pose_frames(1.2, 0.7, 0.0, 0):
            localizer.send(m)
        return bus

    monkeypatch.setattr(lcan, "open_bus_from_args", open_and_send)
    assert main(argv) == 0
    out = capsys.readouterr().out
    heads = []
    while (m := rx.recv(0.2)) is not None:
        if m.arbitration_id == lcan.ID_CAMERA_HEADING:
            heads.append(lcan.from_message(m)[1]["Heading"])
    localizer.shutdown()
    rx.shutdown()
    assert "images 3  headings 3" in out and "no_position 0" in out
    assert heads == pytest.approx([0.0, 0.1, 0.2], abs=math.radians(0.5))


def test_cli_position_from_bus_usage(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["camera", "--folder", "x", "--landmark", "1", "1", "--position", "1", "1",
                 "--position-from-bus"]) == 2
    assert capsys.readouterr().err.startswith("error: --position-from-bus")


# --- --video: a synthetic video file (cv2.VideoWriter, Motion-JPEG) ---------------------------
VIDEO_POSES = [(1.2, 0.7, 0.15 * k - 0.3) for k in range(6)]


@pytest.fixture(scope="module")
def video(tmp_path_factory: pytest.TempPathFactory) -> object:
    import cv2

    room = OmniRenderer.for_world("paper_room")
    rng = np.random.default_rng(4)
    path = tmp_path_factory.mktemp("video") / "omni.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), RATE_HZ, (640, 480))
    assert w.isOpened()
    for pose in VIDEO_POSES:
        w.write(room.render(pose, Conditions(noise_sigma=3.0), rng))
    w.release()
    return path


def test_video_file_frames_at_their_own_times(video: object) -> None:
    ims = list(sources.video_images(str(video), SimClock(2.0), None))
    assert [im.name for im in ims] == [f"frame{k}" for k in range(len(VIDEO_POSES))]
    assert [im.capture_s for im in ims] == pytest.approx(
        [2.0 + k / RATE_HZ for k in range(len(VIDEO_POSES))], abs=1e-6)
    assert ims[0].bgr.shape == (480, 640, 3)


def test_cli_video_file_headings_on_the_bus(video: object,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    room = OmniRenderer.for_world("paper_room")
    rx = can.Bus(interface="virtual", channel="cam17-video")
    rc = main(["camera", "--video", str(video), "--landmark", *map(str, room.landmark_xy),
               "--position", "1.2", "0.7", "--no-pace", "--latency-ms", "30",
               "-c", "cam17-video"])
    got = []
    while (m := rx.recv(0.2)) is not None:
        got.append(lcan.from_message(m)[1])
    rx.shutdown()
    out = capsys.readouterr().out
    assert rc == 0 and f"images {len(VIDEO_POSES)}  headings {len(VIDEO_POSES)}" in out
    assert [s["Counter"] for s in got] == list(range(len(VIDEO_POSES)))
    assert all(s["SampleAge"] == 30 and s["Quality"] == 100 for s in got)
    for s, pose in zip(got, VIDEO_POSES, strict=True):  # through JPEG: within 3 sigma
        err = math.remainder(s["Heading"] - pose[2], 2 * math.pi)
        assert err ** 2 < 9 * s["HeadingVar"], (err, s["HeadingVar"])


def test_cli_video_file_missing(tmp_path: object, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["camera", "--video", str(tmp_path / "none.avi"),  # type: ignore[operator]
               "--paper-phi0", "0", "-c", "cam17-video2"])
    assert rc == 1
    err = capsys.readouterr().err
    assert err.startswith("error: cannot open video device") and "Traceback" not in err
