"""One ``.rrd`` file with its default blueprint, written under its own name until complete."""

from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..sources.frames import SequenceInfo
from ..outputs import OutputError, StagedFile
from . import layout as L
from .framing import cut_to_whole_messages
from .palette import track_colour
from .top_view import Framing

try:
    import resource
except ImportError:  # (Windows has no ulimit)
    resource = None  # type: ignore[assignment]


@dataclass(frozen=True)
class RecordingOptions:
    confidence: float = 0.95  #: probability mass inside the drawn covariance ellipsoids
    trail_frames: int = 30  #: length of the trailing trajectory window
    jpeg_quality: int = 85
    log_images: bool = True
    log_depth: bool = True
    #: depth maps are stored while they average at most this many bytes per frame; past it a map is
    #: skipped and the view keeps the last one (what the tracker uses is never affected)
    depth_bytes_per_frame: int = 150_000
    marker_frames: int = 15  #: frames an event marker stays visible while it fades
    #: per-frame data is sent as columns every this many frames (and at the end): what a killed run can lose
    series_batch: int = 200
    #: ... or sooner, once an entity's buffered encoded images (video frames) pass this many bytes
    batch_bytes: int = 8_000_000
    #: also stream to the viewer at this gRPC URL while writing the file (``run --live`` / ``--connect``);
    #: per-frame data then goes out every frame
    live_url: str | None = None
    #: ``run --interpolate``: after a complete run, each track's short gaps filled ("linear" or "gaussian"),
    #: drawn apart from the tracked boxes (``tracks/filled``), gaps of at most ``max_gap`` frames
    interpolate: str | None = None
    max_gap: int = 0


_WEDGED: list = []  #: recording streams whose writer stopped: Rerun would wait for them forever when they are dropped


def _never_wait_for(rec: rr.RecordingStream) -> None:
    """Keep a stream whose writer is stuck from being dropped (Rerun's drop waits for the writer), and end the
    process without dropping it: the run has already said what it kept, and it exits 2 as failed runs do."""
    if not _WEDGED:
        atexit.register(_exit_now)
    _WEDGED.append(rec)


def _exit_now() -> None:
    with contextlib.suppress(Exception):
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(2)


#: fewer free bytes than this on the recording's disk count as a full disk
_DISK_FULL = 256 * 1024
COMPACT_TIMEOUT_S = 300.0  #: the longest a streamed recording's compaction may take (0.6 s for 8 MB)
_FLUSH_STEP_S = 2.0  #: a flush is waited for in steps this long, the disk looked at between them
#: a flush whose file has not grown for this long has failed (a write error Rerun only logs: ``ulimit -f``, EIO)
_FLUSH_STALL_S = 10.0


_SIZE_LIMIT_REACHED = "it reached this process's file size limit (ulimit -f) of {:.1f} MB"


def _file_size_limit() -> int | None:
    """This process's largest file in bytes (``ulimit -f``), or None where there is none."""
    if resource is None:
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    return None if soft == resource.RLIM_INFINITY else soft


def _batching() -> rr.ChunkBatcherConfig:
    """Chunks cut by time (Rerun's 200 ms tick) rather than every 2 MB: far fewer, larger chunks.

    With the default size cut, a run of many small entities makes so many chunks that memory
    grows with the length of the run; cut by time it stays flat (benchmarks/pipeline_split.py).
    """
    config = rr.ChunkBatcherConfig.DEFAULT()
    config.flush_num_bytes = 64 * 1024 * 1024
    config.flush_num_rows = 100_000
    return config


class RecordingFile:
    """One ``.rrd`` with its default blueprint; several tracker lanes may write into it.

    It is written beside ``path`` under a name of its own and moved over ``path`` when the last
    lane's sink is closed after a complete run (the pipeline always closes them); a run that fails
    or is interrupted leaves ``<stem>.failed.rrd`` / ``<stem>.interrupted.rrd`` and ``path`` untouched.
    """

    def __init__(
        self, path: Path, info: SequenceInfo, trackers: list[str], options: RecordingOptions = RecordingOptions(), depth_maps: bool = True
    ) -> None:
        """``depth_maps=False``: the run has no depth maps to show, so the layout leaves the depth view out."""
        self.staged = StagedFile(Path(path))  # raises OutputError when it cannot be written
        self.path = self.staged.target
        self.info, self.options, self.trackers = info, options, trackers
        self.camera = info.placing_camera()
        self.posed = info.camera is not None and not np.allclose(self.camera.rotation_world_to_camera, np.eye(3))
        self.compare = len(trackers) > 1
        self.rec = rr.RecordingStream("sort3d-viz", recording_id=str(uuid.uuid4()), batcher_config=_batching())
        self._depth_view = depth_maps and options.log_depth
        self.framed = False  #: whether the views were framed on the first people placed (``frame_views``)
        bp = self._blueprint()
        self._context_size = 0  # track ids the shared annotation context describes so far
        self._sinks = 0
        if options.live_url:  # the file and the viewer get the same stream
            self.rec.set_sinks(rr.FileSink(str(self.staged.temp)), rr.GrpcSink(options.live_url), default_blueprint=bp)
        else:
            self.rec.save(self.staged.temp, default_blueprint=bp)
        self.rec.send_recording_name(f"{info.name} / {' vs '.join(trackers)}")
        self._open = 0
        self._outcome = "done"
        self.write_error: str | None = None  #: why the file could not be written (a full disk), once it is known
        self.viewer_lost = False  #: ``--live`` / ``--connect``: the viewer stopped taking the stream (the file did not)

    def _blueprint(self, eye: L.Eye | None = None, top_eye: L.TopEye | None = None) -> rrb.Blueprint:
        size = (self.camera.width, self.camera.height)
        if self.compare:
            return L.comparison_blueprint(self.trackers, self.posed, size, fps=self.info.fps, eye=eye, top_eye=top_eye)
        return L.blueprint(self.trackers[0], self.posed, size, depth_view=self._depth_view, fps=self.info.fps, eye=eye, top_eye=top_eye)

    def frame_views(self, points: np.ndarray, camera_to_world: np.ndarray | None = None) -> None:
        """Open the 3D and top views on the first people placed (camera points ``(N, 3)``; ``camera_to_world`` the
        frame's pose when the camera moves): the layout is sent again, framed, once; a file cut off before then
        opens with the unframed one."""
        people, scene = (None, None) if self.framed else (Framing.of(points), Framing.of(points, with_camera=True))
        if people is None or scene is None:
            return
        self.framed = True
        if self.posed:  # the views are in the z-up world: the eyes go behind and above the people as the camera sees them
            R, camera = ((camera_to_world[:3, :3], camera_to_world[:3, 3]) if camera_to_world is not None
                         else (self.camera.rotation_world_to_camera.T, self.camera.centre))  # camera to world: rotation and centre
            eye = people.world_eye(R @ np.array(people.centre) + camera, R[:, 2])
            top_eye = scene.world_top_eye(R @ np.array(scene.centre) + camera, R[:, 2])
        else:
            eye, top_eye = people.scene_eye(), scene.top_eye()
        self.rec.send_blueprint(self._blueprint(eye, top_eye), make_active=True, make_default=True)

    def add_lane(self) -> bool:
        """A lane's sink (``RecordingSink(file, tracker=...)``) holds the file until it is closed; True for the
        first lane, which logs what every lane shares (the camera, the frames, the depth maps)."""
        self._open += 1
        self._sinks += 1
        return self._sinks == 1

    def class_ids(self, ids: np.ndarray) -> np.ndarray:
        """Track ids as Rerun class ids, first extending the one annotation context (at ``world``) that colours and labels them."""
        top = int(ids.max(initial=0))
        if top >= self._context_size and self._context_size < 65536:
            size = max(self._context_size, 256)
            while size <= top:
                size *= 2
            self._context_size = size = min(size, 65536)
            context = rr.AnnotationContext([(i, f"#{i}", track_colour(i)) for i in range(size)])
            self.rec.log(L.WORLD, context, static=True)  # covers every entity under world/, every lane's
        return ids.astype(np.uint16)  # ids past 65535 wrap (Rerun class ids are 16-bit)

    def hold(self) -> None:
        """Keep the file open past its sinks' close (to annotate it once all lanes are done)."""
        self._open += 1

    def log_summary(self, markdown: str) -> None:
        """The end-of-run table of a comparison, beside the lanes."""
        self.rec.log(L.SUMMARY, rr.TextDocument(markdown, media_type=rr.MediaType.MARKDOWN), static=True)

    def check_written(self) -> None:
        """Raise OutputError when the file can no longer be written (a full disk): Rerun's writer runs in
        its own thread and only reports a failed write when the stream is flushed."""
        if self.write_error is None:
            self._flush()
        if self.write_error is not None:
            raise OutputError(f"{self.path}: cannot be written ({self.write_error})")

    def reserve(self, nbytes: int) -> None:
        """Raise OutputError, before they are sent, when ``nbytes`` more would not fit on the recording's disk:
        Rerun's writer fails on a full disk in a way its stream never recovers from (closing it waits forever)."""
        if self.write_error is None and (limit := _file_size_limit()) is not None and self._written() + nbytes + _DISK_FULL > limit:
            self.write_error = _SIZE_LIMIT_REACHED.format(limit / 1e6)
        if self.write_error is None:
            try:
                free = shutil.disk_usage(self.staged.temp.parent).free
            except OSError:
                return
            if free - nbytes < _DISK_FULL:
                self.write_error = "no space left on the disk"
        if self.write_error is not None:
            raise OutputError(f"{self.path}: cannot be written ({self.write_error})")

    def _flush(self) -> None:
        """Wait for Rerun to write what it was sent; a failed write (a full disk) sets ``write_error`` instead.

        Rerun's writer thread only logs a failed write, and a flush behind one can wait forever, so the
        wait goes in short steps with the disk looked at between them.
        """
        size, moved = self._written(), time.monotonic()
        while True:
            try:
                self.rec.flush(timeout_sec=_FLUSH_STEP_S)
            except RuntimeError as exc:
                if self._disk_full():
                    self.write_error = "no space left on the disk"
                elif self.options.live_url and "grpc" in str(exc).lower():  # the viewer went away: the file goes on
                    if not self.viewer_lost:
                        self.viewer_lost = True
                        print(f"note: the viewer at {self.options.live_url} went away; {self.path} is still written",
                              file=sys.stderr)
                    return
                elif "timed out" not in str(exc):  # any error but "Flush timed out" (still under way: wait on)
                    self.write_error = str(exc)
                else:
                    now, written = time.monotonic(), self._written()
                    if written != size:
                        size, moved = written, now
                    if now - moved < _FLUSH_STALL_S:
                        continue
                    limit = _file_size_limit()
                    self.write_error = (_SIZE_LIMIT_REACHED.format(limit / 1e6) if limit is not None and written + _DISK_FULL > limit else
                                        f"nothing could be written for {_FLUSH_STALL_S:.0f} s (a failing disk, or a viewer that "
                                        "does not take the data)")
                    _never_wait_for(self.rec)
                return
            if self._disk_full():
                self.write_error = "no space left on the disk"
            return

    def _written(self) -> int:
        """Bytes in the file being written so far (-1: it cannot be looked at)."""
        try:
            return self.staged.temp.stat().st_size
        except OSError:
            return -1

    def _disk_full(self) -> bool:
        try:
            return shutil.disk_usage(self.staged.temp.parent).free < _DISK_FULL
        except OSError:
            return False

    def release(self, outcome: str = "done") -> None:
        """One holder is done with the file; the last one finalises it (any failure wins). It never raises:
        a file that could not be written is kept as failed and ``write_error`` says why."""
        self._open -= 1
        if outcome != "done":
            self._outcome = outcome
        if self._open <= 0 and self.staged.final is None:
            if self.write_error is None:
                self._flush()
            if self.write_error is None:  # (Rerun waits forever to close a file whose write failed)
                with contextlib.suppress(RuntimeError):
                    self.rec.disconnect()
            if self.write_error is not None:
                self._outcome = "failed"
            if self._outcome == "done" and self.options.live_url:
                self._compact()
            kept = self.staged.finish(self._outcome)
            if self._outcome != "done":
                with contextlib.suppress(OSError):
                    cut_to_whole_messages(kept)  # a write cut off by a full disk: keep the whole messages

    def _compact(self) -> None:
        """A streamed run sends every frame as it comes, so its file holds ~40 times the chunks of a batched one and
        2.7 times the bytes: Rerun's own ``rrd optimize`` merges them into the file a run without a viewer writes.
        Where it cannot, the file stays as streamed (whole, only larger)."""
        temp = self.staged.temp
        merged = temp.with_name(temp.stem + ".optimized" + temp.suffix)
        try:
            # -I: nothing from the working folder is imported (a rerun.py there would run)
            done = subprocess.run([sys.executable, "-I", "-m", "rerun", "rrd", "optimize", str(temp), "-o", str(merged)],
                                  capture_output=True, timeout=COMPACT_TIMEOUT_S, cwd=temp.parent)
            if done.returncode == 0 and merged.is_file() and merged.stat().st_size > 0:
                os.replace(merged, temp)
        except (OSError, subprocess.SubprocessError):
            pass
        finally:
            with contextlib.suppress(OSError):
                merged.unlink()

    @property
    def final_path(self) -> Path:
        """Where the recording is (or will be) once finished."""
        return self.staged.final or self.staged.kept_as(self._outcome)
