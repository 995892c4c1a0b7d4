"""Where the bridge's poses come from: a camera it reads itself, or the bus.

Both keep, per tag, the last pose seen on the floor and when it was seen, so a tag
out of view keeps its last pose *and ages*: the plant fails its subunit ("not
tracked") past ``tag_timeout_s``, and every frame carries each pose's age.

- ``BusTracker``: an external tracker publishes ``TrackerPosesMessage``s on
  ``tracker/poses`` (floor metres, the reference tag's frame).
- ``CameraTracker`` (``bcsr[hardware]``): OpenCV reads a camera, a video file or an
  MJPEG stream, and pupil-apriltags finds the tag36h11 tags, on a thread of its own
  (never the tick's). The floor is the reference tag's frame, from its pose and the
  camera matrix, or a homography from pixels to floor metres.
"""

import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import zenoh

from bcsr.agents import protocol
from bcsr.world.hardware.config import TrackerConfig

log = logging.getLogger("bcsr.bridge.tracker")


@dataclass(frozen=True)
class TagPose:
    """A tag's last pose on the floor, and when it was seen."""

    x_m: float
    y_m: float
    heading_rad: float
    wall_time_s: float
    """When the camera saw it (``time.time()``)."""
    seen_at_s: float
    """When this bridge read the image it was found in, or received it from the bus
    (``time.monotonic()``): its age counts from here."""


class Tracker(Protocol):
    """A source of tag poses."""

    def poses(self) -> dict[int, TagPose]:
        """Every tag seen so far, at its last pose."""
        ...

    @property
    def dropped(self) -> int:
        """Messages or camera frames that could not be used."""
        ...

    def close(self) -> None:
        """Stop tracking."""
        ...


class _Store:
    """The tags' last poses, shared between the tracker's thread and the tick's."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._poses: dict[int, TagPose] = {}
        self.dropped = 0

    def update(
        self,
        seen: dict[int, tuple[float, float, float]],
        wall_s: float,
        seen_at_s: float | None = None,
    ) -> None:
        now = time.monotonic() if seen_at_s is None else seen_at_s
        with self._lock:
            for tag, (x, y, th) in seen.items():
                self._poses[tag] = TagPose(x, y, th, wall_s, now)

    def drop(self) -> None:
        with self._lock:
            self.dropped += 1

    def poses(self) -> dict[int, TagPose]:
        with self._lock:
            return dict(self._poses)


class BusTracker:
    """Tag poses published on the bus by an external tracker."""

    def __init__(self, session: zenoh.Session, keys: protocol.Keys) -> None:
        self._store = _Store()
        self._subscriber = session.declare_subscriber(
            keys.tracker_poses, self._on_poses
        )

    def _on_poses(self, sample: zenoh.Sample) -> None:
        decoded = protocol.decode_tracker_poses(sample.payload.to_bytes())
        message = decoded.message
        if message is None:
            self._store.drop()
            log.debug("dropped tracker poses: %s", decoded.error)
            return
        self._store.update(
            {
                tag: (x, y, th)
                for tag, x, y, th in zip(
                    message.tags,
                    message.x_m,
                    message.y_m,
                    message.heading_rad,
                    strict=True,
                )
            },
            message.wall_time_s,
        )

    def poses(self) -> dict[int, TagPose]:
        """Every tag seen so far, at its last pose."""
        return self._store.poses()

    @property
    def dropped(self) -> int:
        """Malformed pose messages dropped."""
        return self._store.dropped

    def close(self) -> None:
        """Stop listening."""
        self._subscriber.undeclare()


class FloorCalibration:
    """Image detections to floor poses: by the reference tag, or by a homography."""

    def __init__(self, config: TrackerConfig) -> None:
        self.config = config
        self.homography = (
            None if config.homography is None else np.asarray(config.homography)
        )

    def floor_poses(
        self, detections: list[Any]
    ) -> dict[int, tuple[float, float, float]] | None:
        """Each detected tag's floor pose; None if the floor cannot be known."""
        if self.homography is not None:
            return {d.tag_id: self._through_homography(d) for d in detections}
        reference = next(
            (d for d in detections if d.tag_id == self.config.reference_tag), None
        )
        if reference is None or reference.pose_R is None:
            return None
        to_floor = np.linalg.inv(_transform(reference.pose_R, reference.pose_t))
        poses = {}
        for detection in detections:
            if detection.tag_id == self.config.reference_tag:
                continue
            pose = to_floor @ _transform(detection.pose_R, detection.pose_t)
            heading = math.atan2(pose[1, 0], pose[0, 0])
            poses[detection.tag_id] = (float(pose[0, 3]), float(pose[1, 3]), heading)
        return poses

    def _through_homography(self, detection: Any) -> tuple[float, float, float]:
        """A tag's centre, and its heading: towards its printed top edge."""
        # pupil-apriltags' corners are fixed to the tag: for a tag seen upright (as
        # printed) they are its top right, top left, bottom left and bottom right.
        top_right, top_left, bottom_left, bottom_right = (
            np.asarray(self._apply(c)) for c in np.asarray(detection.corners, float)
        )
        centre = (top_right + top_left + bottom_left + bottom_right) / 4.0
        # Both of the tag's axes, on the floor: "up" and "right" turned a quarter
        # back to "up"; their sum uses all four corners.
        up = top_right + top_left - bottom_left - bottom_right
        right = top_right + bottom_right - top_left - bottom_left
        ahead = up + np.array([-right[1], right[0]])
        return float(centre[0]), float(centre[1]), math.atan2(ahead[1], ahead[0])

    def _apply(self, pixel: np.ndarray) -> tuple[float, float]:
        assert self.homography is not None
        x, y, w = self.homography @ np.array([pixel[0], pixel[1], 1.0])
        return float(x / w), float(y / w)


def _transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3] = rotation
    matrix[:3, 3] = np.asarray(translation).ravel()
    return matrix


class CameraTracker:
    """Tags found in a camera's frames, on a thread of its own (``bcsr[hardware]``)."""

    def __init__(self, config: TrackerConfig) -> None:
        """Open the camera source; ``RuntimeError`` if the extra is not installed."""
        try:
            import cv2
            import pupil_apriltags
        except ImportError as error:
            raise RuntimeError(
                "the camera tracker needs the hardware extra: "
                "pip install 'bcsr[hardware]'"
            ) from error
        self._cv2 = cv2
        self.config = config
        self.calibration = FloorCalibration(config)
        self._detector = pupil_apriltags.Detector(
            families="tag36h11", quad_decimate=config.quad_decimate
        )
        self._store = _Store()
        self._running = True
        self.frames_detected = 0
        self.frames_skipped = 0
        """Frames read but never detected: a newer one came first (see ``_read``)."""
        self._latest: tuple[Any, float, float] | None = None
        self._latest_ready = threading.Condition()
        self._capture = cv2.VideoCapture(_source(config.url))
        if not self._capture.isOpened():
            raise RuntimeError(f"cannot open the camera source {config.url!r}")
        self._threads = [
            threading.Thread(target=self._read, name="bcsr-camera", daemon=True),
            threading.Thread(target=self._track, name="bcsr-tags", daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    def _read(self) -> None:
        """Read frames as fast as the source gives them, keeping only the latest.

        A camera, a file or a stream queues frames until they are read (V4L2's
        buffers, FFmpeg's, the socket's). Read only as fast as detection runs, that
        queue grows whenever detection is slower than the source, and every pose comes
        from an older image while its age counts from the read: on a loaded machine
        the poses lagged the robot by seconds (19 cm) with their ages saying 0.1 s.
        So one thread drains the source and detection takes the newest image. (A
        video file is read as fast as it decodes, so it too gives the frames that
        detection keeps up with, as a live camera would, not every frame.)
        """
        while self._running:
            ok, image = self._capture.read()
            # An image's poses age from when it was read, not from when its tags were
            # found: detection takes a good part of the tracker's latency.
            taken_at, taken_monotonic = time.time(), time.monotonic()
            if not ok:
                self._store.drop()
                time.sleep(0.05)  # a source between frames, or reconnecting
                continue
            with self._latest_ready:
                if self._latest is not None:
                    self.frames_skipped += 1
                self._latest = (image, taken_at, taken_monotonic)
                self._latest_ready.notify()

    def _track(self) -> None:
        cv2 = self._cv2
        while self._running:
            with self._latest_ready:
                self._latest_ready.wait_for(
                    lambda: self._latest is not None or not self._running, 1.0
                )
                if self._latest is None:
                    continue
                (image, taken_at, taken_monotonic), self._latest = self._latest, None
            self.frames_detected += 1
            gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
            detections = self._detector.detect(
                gray,
                estimate_tag_pose=self.config.camera_matrix is not None,
                camera_params=self.config.camera_matrix,
                tag_size=self.config.tag_size_m,
            )
            poses = self.calibration.floor_poses(detections)
            if poses is None:
                self._store.drop()  # no reference tag in view: no floor this frame
                continue
            self._store.update(poses, taken_at, taken_monotonic)

    def poses(self) -> dict[int, TagPose]:
        """Every tag seen so far, at its last pose."""
        return self._store.poses()

    @property
    def dropped(self) -> int:
        """Camera frames unread, or without the reference tag."""
        return self._store.dropped

    def close(self) -> None:
        """Stop the thread and release the camera."""
        self._running = False
        with self._latest_ready:
            self._latest_ready.notify_all()
        for thread in self._threads:
            thread.join(timeout=2.0)
        self._capture.release()


def _source(url: str) -> int | str:
    """A device number stays a number for OpenCV; anything else is a path or URL."""
    return int(url) if url.isdigit() else url
