"""The depth tracker's settings: one default for every dataset, each value with where it comes from."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from .errors import TrackerInputError

Position = Literal["ground", "camera"]
ReportBox = Literal["filtered", "detection"]


@dataclass(frozen=True)
class DepthConfig:
    """Parameters of the depth-aware tracker: one default for every dataset.

    Where each value comes from is said beside it. Published defaults were kept where they exist
    (ByteTrack's scores and IoU thresholds, UCMCTrack's gate and pixel noise, Hybrid-SORT's tracklet
    confidence); most of the rest was chosen on MOT17 train with its public FRCNN detections (4
    sequences), with ``min_hits`` set to keep MOT15's ID switches below the original SORT's. The motion
    modes (the steady and manoeuvring accelerations and how the modes interchange), the metric veto, the
    buffered stage and the heading term were chosen on DanceTrack val (the 9 sequences in ``../shared``):
    non-linear motion and long mutual occlusion. Every value was then checked, unchanged, on the other groups:
    MOT15 train, MOT17 FRCNN, MOT17 with YOLOX-X detections and calibrated cameras, its val half, KITTI val
    pedestrians and the synthetic scenes. Nothing in it names a dataset: the frame rate, the geometry and the
    depth source's noise come from the sequence.

    The adaptive image measurement noise was chosen on the synthetic scenes, the manoeuvring tracks' lower veto
    overlap on DanceTrack.

    Measured with these values (HOTA, TrackEval, ``sort3d-viz sweep``, 2026-12-24): DanceTrack 62.56, MOT15
    42.63, MOT17 FRCNN 50.72, MOT17 YOLOX 75.50, its val half 71.19, KITTI val 46.63, synthetic 61.27. Milder
    modes (onset 0.05/s) keep MOT15 and YOLOX high but give DanceTrack 56.7; a wider gate (12.5) gives
    DanceTrack 60.28 but every other group less: no setting tried was better everywhere.
    """

    use_depth: bool = True  #: False gives the 2D twin (the ablation of what depth adds)
    #: where the metric part lives: ``camera`` (3D from the descriptors' depth, through the frame's camera
    #: or a nominal one) or ``ground`` (feet through the frame's ground plane; without one, image only)
    position: Position = "camera"
    frame_rate: float = 30.0  #: frames per second of the sequence (sets time-based limits and noise)
    high_score: float = 0.6  #: detections at least this confident associate first (ByteTrack's value)
    low_score: float = 0.1  #: below this a detection is ignored; between the two it only continues tracks (ByteTrack)
    birth_score: float = 0.7  #: an unmatched detection starts a track only when this confident (ByteTrack)
    iou_threshold: float = 0.2  #: confirmed stage, pairs not located in metres: they need this IoU (BoT-SORT)
    low_score_iou_threshold: float = 0.5  #: low-score stage, same (ByteTrack)
    tentative_iou_threshold: float = 0.3  #: tentative stage, same (ByteTrack)
    #: coasting tracks still unmatched then try the confident detections left against the box they were
    #: last seen with (OC-SORT's recovery), pairs needing this IoU; ``None``: no such stage
    recovery_iou_threshold: float | None = 0.3
    #: in that stage, pairs judged in metres need this IoU with the last-seen box while the metric model fits
    #: (MOT17 FRCNN: 0 over 0.1) ...
    recovery_metric_min_iou: float = 0.0
    #: ... and up to this one as the adaptive noise has had to grow (``1 - 1/scale`` of the way): where the
    #: metric model does not fit (a moving camera nobody compensated, MOT15's KITTI-13 and ETH-Pedcross2)
    #: a recovery by metres alone misleads
    recovery_metric_min_iou_untrusted: float = 0.3
    #: metric gate on squared Mahalanobis distance plus ``log det S`` (UCMCTrack's threshold)
    metric_gate: float = 10.0
    #: share of the metric term in a pair's cost, the rest ``1 - IoU``: 0.7 was chosen on MOT17 FRCNN; DanceTrack's
    #: tune (issue 22) found 0.8, checked alone on every group: MOT15 +0.60 HOTA, YOLOX and val half +0.12,
    #: DanceTrack +0.06, FRCNN -0.02, synthetic -0.05, KITTI val unchanged (0.85 and 0.9 lose DanceTrack or YOLOX)
    metric_weight: float = 0.8
    #: pairs judged in metres still need this image IoU: MOT17 FRCNN is flat from 0 to 0.3, and 0.2 keeps
    #: MOT15's uncalibrated moving cameras (no frames for motion compensation) from trusting metres alone
    metric_min_iou: float = 0.2
    #: on the ground plane the metric gate may veto only pairs that overlap less than this: a box that covers
    #: the prediction this well is the track's whatever its foot point says (a dancer's raised leg, a body cut
    #: by another's); DanceTrack: ID switches 915 -> 695. Measured depth (``camera`` positions) vetoes at any
    #: overlap: synthetic +0.2, KITTI +0.2 HOTA over vetoing there too
    metric_veto_max_iou: float = 0.5
    #: ... and a track that may be manoeuvring (the IMM's manoeuvring mode) is vetoed below less: the overlap it needs
    #: falls from ``metric_veto_max_iou`` in proportion to that mode's predicted probability, to this once the track
    #: is as likely manoeuvring as not (0.5), never below the stage's own IoU threshold. A dancer's turn or kick moves
    #: the foot point a box gives though the feet stay; a steady walker's foot point stays trustworthy. Added
    #: 2026-12-24 (issue 22), chosen on DanceTrack val (0.4 reached at probability 0.5: 62.56 HOTA, AssA 50.45,
    #: against 60.78 and 47.70 without it; reached at 1.0 / 0.33: 60.64 / 62.10; down to 0.3: 60.93, to the stage's
    #: IoU: 61.75; one lower veto for every track, 0.45-0.48: 60.72-60.82), checked on every other group: MOT15
    #: 42.76 -> 42.63 (265 -> 262 switches), MOT17 FRCNN 50.78 -> 50.72, YOLOX 75.68 -> 75.50, val half 71.30 ->
    #: 71.19, KITTI val and synthetic unchanged (measured depth vetoes at any overlap). The losses are MOT17-02
    #: (YOLOX -0.85), MOT17-09 (FRCNN -0.92) and TUD-Stadtmitte (-1.47): crowds, where less overlap is as often a
    #: person at another distance. ``None``: the same veto for every track
    metric_veto_max_iou_manoeuvring: float | None = 0.4
    #: Hybrid-SORT's tracklet confidence: a pair costs this much more per unit of difference between the
    #: detection's score and the track's score extrapolated from its last two (in units of ``1 - IoU``):
    #: a person stepping behind another loses score as they go, the one in front keeps it (Hybrid-SORT's 1)
    score_weight: float = 1.0
    #: OC-SORT's velocity direction consistency (``direction``): a pair gains up to half this, times the detection's
    #: score, when the detection lies where the track's own detections were heading, and pays as much when opposite.
    #: Without ``direction_sure_motion``, 0.2 gives DanceTrack +0.85 HOTA (dancers crossing no longer bounce:
    #: dancetrack0097 67.7 -> 77.5) but MOT15 -0.61, val half -0.42, YOLOX -0.31. With it (0.5), chosen on DanceTrack
    #: (0.15 / 0.2 / 0.25: 60.17 / 60.23 / 60.40 against 59.93 without the term, 2026-12-23, the buffered stage and
    #: the image motion from tracks on) and checked on every other group at 0.25: MOT15 42.35 -> 42.45, val half
    #: 70.94 -> 71.14, YOLOX 75.54 -> 75.57, FRCNN 50.75 -> 50.74, KITTI train and synthetic level
    direction_weight: float = 0.25
    #: a heading counts in full once the track has moved this much (a fraction of its box height) over the
    #: observations it spans, less in proportion below: standing people have only box jitter for a heading.
    #: Chosen on DanceTrack with the weight (0.3 / 0.5 / 0.7 at weight 0.2: 60.13 / 60.23 / 60.17; 1.0 gives YOLOX -0.19)
    direction_sure_motion: float = 0.5
    #: Hybrid-SORT's height-modulated IoU in the cost: IoU times the overlap of the boxes' vertical extents, which
    #: tells apart people side by side at different distances (the gates stay on IoU). Off: DanceTrack +0.65
    #: HOTA, FRCNN +0.10, but MOT15 -0.17, YOLOX -0.34, val half -0.47
    height_modulated_iou: bool = False
    #: C-BIoU's buffered IoU as a stage after the low-score one: confirmed tracks still free meet the confident
    #: detections left with both boxes grown by this fraction of their size on every side (0: no such stage).
    #: Chosen on DanceTrack with ``buffered_stage_motion``; alone (every track) 0.5 gave DanceTrack +1.4 HOTA but
    #: MOT17 YOLOX -1.0, val half -0.7, FRCNN -0.35. Its gain comes through grown boxes that overlap well passing
    #: the metric gate (judged by the boxes' own IoU there, the stage is level everywhere)
    buffered_stage: float = 0.5
    #: the buffered stage takes only tracks whose predicted image speed is at least this fraction of their box
    #: height a frame (dancers, not a crowd walking at 30 fps: MOT17-04's median is 0.004, its 90th percentile
    #: 0.011; dancetrack0081's 0.008 and 0.043). Chosen on DanceTrack (0.015 / 0.03 / 0.04 / 0.06: 59.59 / 59.93 /
    #: 59.90 / 59.50 HOTA against 59.39 without the stage); at 0.03, checked elsewhere: MOT15 42.09 -> 42.12,
    #: MOT17 FRCNN 50.75 and val half 70.94 unchanged, YOLOX 75.57 -> 75.54, KITTI train and synthetic unchanged
    buffered_stage_motion: float = 0.03
    #: where a frame's view brings no image motion (no frames, no ``gmc.txt``), read it off the tracks: the
    #: common shift of the recently matched tracks' predictions onto the confident detections (tracker.track_motion).
    #: Its thresholds were chosen on MOT15 train (HOTA 42.12 -> 42.35, 241 -> 233 switches; ETH-Pedcross2 +0.5) and
    #: checked with the ``gmc.txt`` of MOT17 and DanceTrack withheld: MOT17-05 (a walking camera) +1.5 HOTA with
    #: YOLOX and +0.2 with FRCNN, the still MOT17 cameras level, DanceTrack val -0.1 with 603 switches against 616
    image_motion_from_tracks: bool = True
    #: the tracks' last detections and remembered heading move with the image motion too (Deep OC-SORT), not
    #: only their predictions: the box a recovery looks for, and a heading, in this frame's pixels. Off: measured
    #: on every group (2026-12-24), MOT17 FRCNN 50.72 -> 50.88 HOTA (MOT17-05, the walking camera, 43.03 -> 45.08,
    #: 25 -> 21 switches) but DanceTrack val 62.56 -> 62.37 (dancetrack0019, a zooming camera, -1.80) and val half
    #: 71.19 -> 71.14; MOT15, YOLOX, KITTI and synthetic level. The heading alone moved: FRCNN 50.83, DanceTrack
    #: 62.33; the boxes alone: FRCNN 50.74, DanceTrack 62.39
    observations_follow_camera: bool = False
    min_hits: int = 3  #: frames a track must be detected in (birth included) to be confirmed (SORT's; MOT15 switches)
    #: a track found again after missing, in a match another track could have had, is reported once
    #: matched this many frames running (OC-SORT makes every re-found track wait; 1: at once). 2 was set for
    #: MOT15's switches before the IMM and the later stages; re-chosen on MOT17 FRCNN (2 / 1: 50.74 / 50.78 HOTA,
    #: 90 switches both) and checked on every other group, each higher at 1 (2026-12-23): DanceTrack 60.40 -> 60.52
    #: (592 -> 560 switches), MOT15 42.45 -> 42.59 (231 -> 261 switches, its twin's 256 -> 279), YOLOX 75.57 ->
    #: 75.68, val half 71.14 -> 71.30, KITTI val 45.71 -> 46.64, synthetic 60.09 -> 60.74
    report_after_gap: int = 1
    #: a track hidden behind a nearer matched one is still reported at its prediction this long (0: never);
    #: MOT17 FRCNN +0.3 HOTA, synthetic +1.8, at the cost of MOT15's moving cameras -0.2
    report_hidden_seconds: float = 0.2
    max_age_seconds: float = 1.5  #: a confirmed track may go unmatched this long in the open (MOT17 FRCNN)
    #: the same limit in frames, SORT's ``max_age``: when set it replaces ``max_age_seconds``
    max_age: int | None = None
    #: and this long while a nearer matched track covers it, depth order telling who hides whom (MOT17 FRCNN)
    max_age_occluded_seconds: float = 3.0
    std_position: float = 1.0 / 20.0  #: image position noise as a fraction of box size (DeepSORT, BoT-SORT)
    std_velocity: float = 1.0 / 160.0  #: image velocity noise as a fraction of box size (DeepSORT, BoT-SORT)
    #: metres per second squared: how abruptly a person walking steadily changes speed (DanceTrack, with the
    #: manoeuvring mode beside it; alone, MOT17 FRCNN chose 1)
    acceleration_std: float = 0.6
    #: interacting multiple models (IMM): a second motion mode for a person manoeuvring (turning, dancing,
    #: breaking into a run), with this acceleration; each track's filter runs in both modes and the detections
    #: say which it is in (DanceTrack: ID switches 695 -> 572 with the steady mode at 0.5); ``None``: one mode
    manoeuvre_acceleration_std: float | None = 4.2
    manoeuvre_onset_rate: float = 0.1  #: per second: how often a steady walker starts manoeuvring (DanceTrack)
    manoeuvre_end_rate: float = 1.0  #: per second: how soon a manoeuvre ends (DanceTrack)
    manoeuvre_initial: float = 0.1  #: a new track's probability of manoeuvring (DanceTrack)
    initial_speed_std: float = 0.3  #: metres per second: a new track's speed uncertainty
    #: how fast the acceleration noise follows confident matches that fit worse than it predicts (0: fixed);
    #: it is what lets a car-mounted camera's sequence (MOT15 KITTI-13) keep its metric gate
    noise_adaptation: float = 0.3
    max_noise_scale: float = 1e4  #: the adaptive acceleration variance grows at most this many times
    #: how fast the image measurement noise (box centre and size) follows confident one-frame matches whose
    #: median NIS in a frame exceeds a consistent model's (chi-square, 4 dof): a step of ``(median / expected)
    #: ** rate`` a frame, never below the configured noise (0: fixed). Where the detector's boxes jitter more
    #: than ``std_position`` says (the synthetic detector: median NIS about twice the expected; PETS09 1.5),
    #: the filter smooths them more; where they fit (MOT17's median NIS is 0.02-0.14 of the expected,
    #: DanceTrack's 0.1-0.4) it stays as it was. The rate, 0.3, is the acceleration noise's
    #: (``noise_adaptation``), not tuned.
    #: Added 2026-12-24 (issue 22), chosen on the synthetic scenes (HOTA 60.74 -> 61.27, each of the 12 scenes
    #: up 0.2-1.1; a cap of 2: 61.21), checked on every other group: MOT15 42.59 -> 42.76, DanceTrack val
    #: 60.52 -> 60.78 (AssA 47.10 -> 47.70), KITTI val 46.64 -> 46.63, MOT17 FRCNN, YOLOX and val half
    #: unchanged (their boxes fit: it never grows)
    measurement_noise_adaptation: float = 0.3
    max_measurement_noise_scale: float = 4.0  #: the adaptive image measurement variance grows at most this many times
    #: frames with fewer confident matches leave it as it is: the median of a few NIS wanders (chosen on DanceTrack
    #: val, four dancers to a scene in some: 1 -> 4 took its change from -0.21 to +0.26 HOTA)
    measurement_noise_min_matches: int = 4
    foot_noise: float = 0.05  #: pixel noise of a box's foot (or centre) point, a fraction of its height (UCMCTrack)
    depth_noise_relative: float = 0.05  #: measured depth's std as a fraction of depth (the depth source's)
    depth_noise_absolute: float = 0.10  #: measured depth's std floor, metres
    #: where in a detection's depth range [z_min, z_max] the person is taken to be (1: far side,
    #: since what hides part of a person stands in front of them)
    depth_reference: float = 0.5
    depth_spread_weight: float = 1.0  #: how much the depth spread inside a box adds to its depth variance
    report_box: ReportBox = "filtered"  #: report the track's filtered box or the matched detection's
    #: a track found again after coasting is re-filtered through the gap from a straight-line path
    #: between its last and new detections (OC-SORT), so coasting does not leave its velocity wrong
    reupdate_after_gap: bool = True

    def __post_init__(self) -> None:
        if self.position not in ("ground", "camera"):
            raise TrackerInputError(f"position must be 'ground' or 'camera', got {self.position!r}")
        if self.report_box not in ("filtered", "detection"):
            raise TrackerInputError(f"report_box must be 'filtered' or 'detection', got {self.report_box!r}")
        if self.metric_veto_max_iou_manoeuvring is not None and self.metric_veto_max_iou_manoeuvring > self.metric_veto_max_iou:
            raise TrackerInputError("metric_veto_max_iou_manoeuvring must not exceed metric_veto_max_iou")
        if not self.low_score <= self.high_score <= self.birth_score:
            raise TrackerInputError("scores must satisfy low_score <= high_score <= birth_score")
        if self.frame_rate <= 0:
            raise TrackerInputError("frame_rate must be positive")
        if self.max_age is not None and self.max_age < 1:
            raise TrackerInputError("max_age must be at least 1 frame")
        if self.acceleration_std <= 0 or (self.manoeuvre_acceleration_std is not None and self.manoeuvre_acceleration_std <= 0):
            raise TrackerInputError("accelerations must be positive")
        if min(self.manoeuvre_onset_rate, self.manoeuvre_end_rate) < 0 or not 0.0 <= self.manoeuvre_initial <= 1.0:
            raise TrackerInputError("manoeuvre rates must be >= 0 and manoeuvre_initial within [0, 1]")
