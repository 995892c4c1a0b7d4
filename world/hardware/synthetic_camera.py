"""The rig's camera: tag36h11 tags drawn at the simulated poses, served as MJPEG.

``SyntheticCamera`` draws an overhead view of the floor: white, with each subunit's
5 cm tag where the model has it, turned to its heading, blurred and with sensor noise
(seeded), as a 1920 × 1080 frame like the lab's camera. ``MjpegServer`` serves the
latest frame as a ``multipart/x-mixed-replace`` stream on loopback, which OpenCV
opens as a camera (``cv2.VideoCapture("http://127.0.0.1:PORT/stream.mjpg")``), so the
bridge's real detector (pupil-apriltags) reads it as it would the lab's camera.

The view is a plain scale: floor (x, y) in metres is pixel (u, v) =
(u0 + s x, v0 − s y). ``homography()`` gives its inverse for the robot file.
A tag is drawn "upright" (as printed) when it faces the floor's +y, and turned
with the heading from there, so a tag's heading is the direction of its printed
top edge.
"""

import http.server
import math
import threading
from dataclasses import dataclass

import numpy as np

TAG_FAMILY = "tag36h11"


@dataclass(frozen=True)
class View:
    """What the camera sees: the floor's extent and resolution."""

    width_px: int = 1920
    height_px: int = 1080
    pixels_per_m: float = 600.0
    left_m: float = -0.8
    """The floor x at the image's left edge."""
    top_m: float = 0.9
    """The floor y at the image's top edge."""

    def to_pixel(self, x_m: float, y_m: float) -> tuple[float, float]:
        """A floor point's pixel."""
        s = self.pixels_per_m
        return (x_m - self.left_m) * s, (self.top_m - y_m) * s

    def homography(self) -> list[list[float]]:
        """Pixels to floor metres, for the robot file's ``tracker.homography``."""
        s = self.pixels_per_m
        return [[1.0 / s, 0.0, self.left_m], [0.0, -1.0 / s, self.top_m], [0, 0, 1.0]]


class SyntheticCamera:
    """Draws tags at given floor poses (OpenCV, ``bcsr[hardware]``)."""

    def __init__(
        self,
        view: View | None = None,
        tag_size_m: float = 0.05,
        noise_std: float = 4.0,
        blur_px: float = 0.8,
        seed: int = 0,
    ) -> None:
        import cv2

        self._cv2 = cv2
        self.view = view or View()
        self.tag_size_m = tag_size_m
        self.noise_std = noise_std
        self.blur_px = blur_px
        self._rng = np.random.default_rng(seed)
        self._dictionary = cv2.aruco.getPredefinedDictionary(
            cv2.aruco.DICT_APRILTAG_36h11
        )
        self._bitmaps: dict[int, np.ndarray] = {}

    def _bitmap(self, tag: int) -> np.ndarray:
        """The tag as printed, 8 cells of 10 px (its black border included)."""
        if tag not in self._bitmaps:
            self._bitmaps[tag] = self._cv2.aruco.generateImageMarker(
                self._dictionary, tag, 80
            )
        return self._bitmaps[tag]

    def render(self, tags: dict[int, tuple[float, float, float]]) -> np.ndarray:
        """A grey frame with each tag id at its floor pose (x m, y m, heading rad)."""
        cv2, view = self._cv2, self.view
        image = np.full((view.height_px, view.width_px), 235, dtype=np.uint8)
        side_px = self.tag_size_m * view.pixels_per_m
        for tag, (x, y, heading) in tags.items():
            bitmap = self._bitmap(tag)
            u, v = view.to_pixel(x, y)
            half = int(math.ceil(side_px * 0.75)) + 2
            left, top = int(u) - half, int(v) - half
            if left < 0 or top < 0:
                continue
            right, bottom = left + 2 * half, top + 2 * half
            if right > view.width_px or bottom > view.height_px:
                continue
            # Bitmap (column, row) about its centre to image pixels: its "up" (−row)
            # goes along the heading, its right (+column) 90° clockwise of it (the
            # image's v points down, the floor's y up).
            k = side_px / bitmap.shape[0]
            s, c = math.sin(heading), math.cos(heading)
            linear = k * np.array([[s, -c], [c, s]])
            centre_bitmap = np.array([bitmap.shape[1], bitmap.shape[0]]) / 2.0
            offset = np.array([u - left, v - top]) - linear @ centre_bitmap
            matrix = np.hstack([linear, offset[:, None]])
            patch = image[top:bottom, left:right]
            cv2.warpAffine(
                bitmap,
                matrix,
                (patch.shape[1], patch.shape[0]),
                dst=patch,
                flags=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_TRANSPARENT,
            )
        if self.blur_px > 0:
            image = cv2.GaussianBlur(image, (0, 0), self.blur_px)
        if self.noise_std > 0:
            cv2.setRNGSeed(int(self._rng.integers(2**31)))  # seeded, frame by frame
            noise = np.empty(image.shape, np.int16)
            cv2.randn(noise, 0.0, self.noise_std)
            image = cv2.add(image, noise, dtype=cv2.CV_8U)  # saturating, in C++
        return image

    def jpeg(self, image: np.ndarray, quality: int = 90) -> bytes:
        """The frame as JPEG bytes."""
        ok, data = self._cv2.imencode(
            ".jpg", image, [self._cv2.IMWRITE_JPEG_QUALITY, quality]
        )
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        return data.tobytes()


class MjpegServer:
    """The latest JPEG frame, streamed to every client that asks, on loopback."""

    BOUNDARY = "bcsrframe"

    def __init__(self, host: str = "127.0.0.1", port: int = 0) -> None:
        self._condition = threading.Condition()
        self._frame: bytes | None = None
        self._serial = 0
        self._running = True
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # http.server's name for it
                self.send_response(200)
                self.send_header(
                    "Content-Type",
                    f"multipart/x-mixed-replace; boundary={server.BOUNDARY}",
                )
                self.end_headers()
                seen = -1
                try:
                    while server._running:
                        frame, seen = server._next_frame(seen)
                        if frame is None:
                            continue
                        self.wfile.write(
                            f"--{server.BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                            f"Content-Length: {len(frame)}\r\n\r\n".encode()
                            + frame
                            + b"\r\n"
                        )
                except (BrokenPipeError, ConnectionResetError):
                    pass  # the client left

            def log_message(self, format: str, *args: object) -> None:
                pass  # the rig's log is not a web server's

        self._http = http.server.ThreadingHTTPServer((host, port), Handler)
        self._http.daemon_threads = True
        self.port = self._http.server_address[1]
        self._thread = threading.Thread(
            target=self._http.serve_forever, name="bcsr-mjpeg", daemon=True
        )
        self._thread.start()

    @property
    def url(self) -> str:
        """Where OpenCV opens the stream."""
        return f"http://127.0.0.1:{self.port}/stream.mjpg"

    def publish(self, jpeg: bytes) -> None:
        """Make ``jpeg`` the frame every client gets next."""
        with self._condition:
            self._frame, self._serial = jpeg, self._serial + 1
            self._condition.notify_all()

    def _next_frame(self, seen: int) -> tuple[bytes | None, int]:
        with self._condition:
            self._condition.wait_for(
                lambda: self._serial != seen or not self._running, timeout=1.0
            )
            if self._serial == seen:
                return None, seen
            return self._frame, self._serial

    def close(self) -> None:
        """Stop serving."""
        self._running = False
        with self._condition:
            self._condition.notify_all()
        self._http.shutdown()
        self._http.server_close()
