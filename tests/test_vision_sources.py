"""Frame sources and the background tracker thread: the SITL's MJPEG server read by
cv2.VideoCapture, a folder of rendered frames, a video file."""

from __future__ import annotations

import math
import threading
import urllib.request

import cv2
import numpy as np
import pytest

from sitl.camera import FrameWriter, MjpegServer
from vision_support import renderer
from usv_companion.core.types import Pose
from usv_companion.vision import Tracker, TrackerConfig
from usv_companion.vision.sources import FolderSource, TrackerThread, VideoSource, open_source

POSE = Pose(1.6, 3.3, 0.7)


class SceneClock:
    """Frames of the scene, one step of 0.06 s per call (thread-safe)."""

    def __init__(self, r):
        self.r, self.k, self.lock = r, 0, threading.Lock()

    def __call__(self):
        with self.lock:
            k = self.k
            self.k += 1
        return self.r.render(6.0 + 0.06 * k, POSE, frame_index=k)


@pytest.fixture(scope="module")
def scene():
    r = renderer()
    return r, r.camera.calibration()


def test_mjpeg_server_is_read_by_videocapture(scene):
    r, cal = scene
    with MjpegServer(SceneClock(r), rate_hz=50.0) as server:
        assert server.port > 0 and server.url.startswith("http://127.0.0.1:")
        cap = cv2.VideoCapture(server.url)
        try:
            assert cap.isOpened()
            frames = []
            for _ in range(5):
                ok, img = cap.read()
                assert ok and img.shape == (480, 640, 3)
                frames.append(img)
        finally:
            cap.release()
        with urllib.request.urlopen(f"http://127.0.0.1:{server.port}/snapshot.jpg", timeout=10) as resp:
            assert resp.headers["Content-Type"] == "image/jpeg"
            snap = cv2.imdecode(np.frombuffer(resp.read(), np.uint8), cv2.IMREAD_COLOR)
        assert snap.shape == (480, 640, 3)
    # the decoded stream still tracks to the centimetre
    obs = Tracker(TrackerConfig(), cal).process(frames[-1], 0.0)
    assert obs.pose is not None
    assert math.hypot(obs.pose.north - POSE.north, obs.pose.east - POSE.east) < 0.01


def test_mjpeg_server_publish_mode_and_404(scene):
    r, _ = scene
    server = MjpegServer(rate_hz=50.0)
    server.start()
    try:
        server.publish(r.render(6.0, POSE, frame_index=0))
        cap = cv2.VideoCapture(server.url)
        ok, img = cap.read()
        cap.release()
        assert ok and img.shape == (480, 640, 3)
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(f"http://127.0.0.1:{server.port}/nothing", timeout=10)
        assert err.value.code == 404
    finally:
        server.stop()


def test_tracker_thread_on_the_mjpeg_stream_and_camera_stopping(scene):
    """Observations flow off the calling thread; when the camera stops, they just age."""
    r, cal = scene
    server = MjpegServer(SceneClock(r), rate_hz=40.0)
    server.start()
    source = VideoSource(server.url, reconnect_s=0.5, timeout_s=2.0)
    thread = TrackerThread(source, Tracker(TrackerConfig(), cal)).start()
    try:
        assert thread.wait_for_frames(5, timeout=30.0)
        obs = thread.latest()
        assert obs is not None and obs.pose is not None and obs.timestamp > 0
        assert thread.updated_at is not None
        assert math.hypot(obs.pose.north - POSE.north, obs.pose.east - POSE.east) < 0.01
        server.stop()                              # the camera goes away
        for _ in range(20):                        # buffered frames drain, then nothing comes
            if not thread.wait_for_frames(thread.frames + 1, timeout=1.0):
                break
        stale = thread.latest()
        assert stale is not None                   # the last observation stays, ageing
        assert not thread.wait_for_frames(thread.frames + 1, timeout=1.0)
        assert thread.latest() is stale and thread.running      # still trying to reconnect
    finally:
        thread.stop()
        server.stop()
    assert not thread.running


def test_folder_source_with_timestamps_and_thread(tmp_path, scene):
    r, cal = scene
    times = [6.0 + 0.06 * k for k in range(8)]
    with FrameWriter(tmp_path) as w:
        for k, t in enumerate(times):
            w.write(r.render(t, POSE, frame_index=k), t)
    src = FolderSource(tmp_path)
    frames = list(src)
    assert [f.index for f in frames] == list(range(8))
    assert [f.timestamp for f in frames] == pytest.approx(times)
    assert all(f.image.shape == (480, 640, 3) for f in frames)

    seen = []
    thread = TrackerThread(open_source(str(tmp_path)), Tracker(TrackerConfig(), cal), on_observation=seen.append)
    thread.start()
    assert thread.wait_for_frames(8, timeout=30.0)
    thread.stop()
    assert thread.ended and len(seen) == 8
    assert all(o.pose is not None for o in seen)
    assert [o.timestamp for o in seen] == pytest.approx(times)


def test_folder_source_without_timestamps_uses_fps_and_survives_bad_files(tmp_path, scene):
    r, cal = scene
    for k in range(3):
        cv2.imwrite(str(tmp_path / f"img_{k}.jpg"), r.render(6.0, POSE, frame_index=k))
    (tmp_path / "img_3.jpg").write_bytes(b"not a jpeg")
    (tmp_path / "notes.txt").write_text("ignored")
    frames = list(FolderSource(tmp_path, fps=10.0))
    assert [f.timestamp for f in frames] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert frames[3].image is None
    obs = Tracker(TrackerConfig(), cal).process(frames[3].image, frames[3].timestamp)
    assert obs.pose is None and "invalid_frame" in obs.flags


def test_video_file_source(tmp_path, scene):
    r, cal = scene
    path = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 16.0, (640, 480))
    assert vw.isOpened()
    for k in range(6):
        vw.write(r.render(6.0 + k / 16.0, POSE, frame_index=k))
    vw.release()
    src = open_source(str(path))
    assert isinstance(src, VideoSource) and not src.live
    frames = list(src)
    src.close()
    assert len(frames) == 6
    ts = [f.timestamp for f in frames]
    assert ts == sorted(ts) and ts[1] - ts[0] == pytest.approx(1 / 16.0, abs=1e-3)
    obs = Tracker(TrackerConfig(), cal).process(frames[-1].image, ts[-1])
    assert obs.pose is not None


def test_open_source_dispatch(tmp_path):
    assert isinstance(open_source(str(tmp_path)), FolderSource)
    missing = open_source(str(tmp_path / "missing.mp4"))
    assert isinstance(missing, VideoSource) and missing.ended and missing.read() is None
    assert VideoSource("rtsp://127.0.0.1:1/x", timeout_s=0.5).live
