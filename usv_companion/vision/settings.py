"""Camera tracker settings: typed configuration and its YAML section (schema in docs/camera.md).

    camera:
      source: "http://127.0.0.1:8080/stream.mjpg"    # device index, file, URL or image folder
      calibration: pool_calibration.yaml   # a file (relative to this YAML), a mapping, or
                                           # {leds: {colour: cyan, points: [...]}}: self-calibrate
      colours: {red: {h: [170, 8], s: [130, 255], v: [150, 255]}}   # adds to / overrides defaults
      vessel: {markers: leds, bow: red, stern: green, baseline_m: 0.34}
      target: {markers: leds, bow: magenta, stern: orange, baseline_m: 0.34}
      obstacles: {colours: [white, yellow], margin_m: 0.0, fit: moments}
      quality: {min_mean_level: 20, max_saturated_fraction: 0.25, min_sharpness: 0.15}
      tracks: {gate_m: 0.3, max_age_s: 1.0}
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Union

import cv2

from ..config import ConfigError, Section, read_yaml
from .calibration import Calibration, LedCalibration
from .colour import DEFAULT_COLOURS, HsvRange
from .quality import QualityConfig
from .tracks import TrackConfig


@dataclass(frozen=True)
class BodyConfig:
    """How a boat (the vessel or the target) is marked and located."""

    markers: str = "leds"                 # "leds", "aruco" or "none"
    bow: Optional[str] = "red"            # LED colour names; stern None = one LED, position only
    stern: Optional[str] = "green"
    baseline_m: Optional[float] = 0.34    # expected bow-stern LED distance (None: any)
    baseline_tolerance_m: float = 0.06
    offset_forward_m: float = 0.0         # reported position = LED midpoint + this offset
    offset_starboard_m: float = 0.0
    heading_offset_rad: float = 0.0       # added to the stern->bow (or tag) heading
    marker_height_m: float = 0.0          # LEDs above the water (parallax; needs camera position)
    length_m: float = 0.45                # hull footprint, masked out of the obstacle search
    beam_m: float = 0.20
    min_area_px: float = 3.0              # LED blob area limits, full-resolution pixels
    max_area_px: float = 2000.0
    aruco_id: Optional[int] = None        # for markers: aruco (None: the first tag found)
    aruco_dictionary: str = "DICT_4X4_50"


@dataclass(frozen=True)
class ObstacleConfig:
    enabled: bool = True
    colours: tuple = ("white", "yellow")
    min_area_m2: float = 0.005
    fit: str = "moments"                  # "moments" or "minimal" (see obstacles.py)
    edge_px: float = 0.5                  # half a pixel: contours run inside the edge
    margin_m: float = 0.0                 # added to both semi-axes
    body_margin_m: float = 0.03           # the boats' hull footprints, grown by this, are not obstacles
    every_n_frames: int = 1               # segment obstacles on every n-th frame (tracks in between)


@dataclass(frozen=True)
class TrackerConfig:
    colours: dict = field(default_factory=lambda: dict(DEFAULT_COLOURS))
    vessel: BodyConfig = BodyConfig()
    target: BodyConfig = BodyConfig(bow="magenta", stern="orange")
    obstacles: ObstacleConfig = ObstacleConfig()
    quality: QualityConfig = QualityConfig()
    tracks: TrackConfig = TrackConfig()
    search_width_px: int = 320            # colour search runs on a copy this wide, refined at full size

    def colour(self, name: str) -> HsvRange:
        return self.colours[name]


@dataclass(frozen=True)
class SourceConfig:
    """Where frames come from: see sources.open_source."""

    spec: Union[int, str, None] = None
    fps: Optional[float] = None           # folder of images without timestamps.csv; files: pace
    realtime: bool = False                # files and folders: deliver at their own pace
    reconnect_s: float = 1.0              # live streams: wait this long before reopening


@dataclass(frozen=True)
class CameraConfig:
    tracker: TrackerConfig
    calibration: Union[Calibration, LedCalibration, None]
    source: SourceConfig


def load_camera_config(path, key: Optional[str] = None) -> CameraConfig:
    """The camera section of a YAML file (the whole file, or its mapping under `key`)."""
    path = Path(path)
    data = read_yaml(path)
    sec = Section(data, str(path))
    if key is not None:
        sec = sec.section(key, required=True)
    return camera_config_from(sec, path.parent)


def camera_config_from(sec: Section, base_dir: Path = Path(".")) -> CameraConfig:
    """Parse a camera section; `base_dir` resolves a calibration file path."""
    source = _source(sec)
    tracker = tracker_config_from(sec, consume_all=False)
    calibration = None
    if sec.has("calibration"):
        raw = sec.raw("calibration")
        if isinstance(raw, str):
            calibration = Calibration.load((Path(base_dir) / raw).resolve())
        elif isinstance(raw, dict) and "leds" in raw:
            calibration = LedCalibration.from_section(Section(raw, sec.file, sec._key("calibration")), tracker.colours)
        else:
            calibration = Calibration.from_section(Section(raw, sec.file, sec._key("calibration")))
    sec.done()
    return CameraConfig(tracker, calibration, source)


def tracker_config_from(sec: Section, consume_all: bool = True) -> TrackerConfig:
    """TrackerConfig from a section's `colours`, `vessel`, `target`, `obstacles`, `quality`,
    `tracks` and `search_width_px` keys."""
    colours = dict(DEFAULT_COLOURS)
    cs = sec.section("colours")
    for name in list(cs.data):
        colours[name] = _hsv(cs.section(name))
    cs.done()
    d = TrackerConfig()
    vessel = _body(sec.section("vessel"), d.vessel, colours) if sec.has("vessel") else d.vessel
    if sec.has("target") and sec.raw("target") is None:
        target = BodyConfig(markers="none")
    else:
        target = _body(sec.section("target"), d.target, colours) if sec.has("target") else d.target
    obstacles = _obstacles(sec.section("obstacles"), colours) if sec.has("obstacles") else d.obstacles
    quality = _numbers_into(sec.section("quality"), QualityConfig)
    tracks = _numbers_into(sec.section("tracks"), TrackConfig)
    width = sec.integer("search_width_px", d.search_width_px)
    if width < 32:
        raise ConfigError(sec.file, sec._key("search_width_px"), "expected an integer >= 32")
    if consume_all:
        sec.done()
    return TrackerConfig(colours, vessel, target, obstacles, quality, tracks, width)


def _source(sec: Section) -> SourceConfig:
    d = SourceConfig()
    spec = sec.raw("source", None)
    if spec is not None and (isinstance(spec, bool) or not isinstance(spec, (int, str))):
        raise ConfigError(sec.file, sec._key("source"), "expected a device index, a file, a URL or a folder")
    fps = sec.number("fps", None, positive=True) if sec.has("fps") else None
    realtime = sec.boolean("realtime", d.realtime)
    reconnect = sec.number("reconnect_s", d.reconnect_s, minimum=0.0)
    return SourceConfig(spec, fps, realtime, reconnect)


def _hsv(s: Section) -> HsvRange:
    def pair(key, top, default):
        v = s.raw(key, default)
        if (not isinstance(v, list) or len(v) != 2 or not all(isinstance(x, int) and not isinstance(x, bool) for x in v)
                or not all(0 <= x <= top for x in v)):
            raise ConfigError(s.file, s._key(key), f"expected [low, high], integers from 0 to {top}")
        return v
    h = pair("h", 179, ...)
    sat = pair("s", 255, [0, 255])
    val = pair("v", 255, [0, 255])
    s.done()
    if sat[0] > sat[1] or val[0] > val[1]:
        raise ConfigError(s.file, s.path, "s and v ranges need low <= high (only h may wrap)")
    return HsvRange(h[0], h[1], sat[0], sat[1], val[0], val[1])


def _colour_name(s: Section, key: str, colours: dict, default):
    if not s.has(key):
        return default
    v = s.raw(key)
    if v is None:
        return None
    if not isinstance(v, str) or v not in colours:
        raise ConfigError(s.file, s._key(key), f"expected a colour name ({', '.join(sorted(colours))}), got {v!r}")
    return v


def _body(s: Section, d: BodyConfig, colours: dict) -> BodyConfig:
    kw = {}
    kw["markers"] = s.string("markers", d.markers, choices=("leds", "aruco", "none"))
    kw["bow"] = _colour_name(s, "bow", colours, d.bow)
    kw["stern"] = _colour_name(s, "stern", colours, d.stern)
    if s.has("baseline_m"):
        kw["baseline_m"] = None if s.raw("baseline_m") is None else s.number("baseline_m", positive=True)
    for k in ("baseline_tolerance_m", "marker_height_m", "min_area_px", "max_area_px", "length_m", "beam_m"):
        if s.has(k):
            kw[k] = s.number(k, minimum=0.0)
    for k in ("offset_forward_m", "offset_starboard_m"):
        if s.has(k):
            kw[k] = s.number(k)
    kw["heading_offset_rad"] = s.angle("heading_offset", d.heading_offset_rad)
    if s.has("aruco_id"):
        kw["aruco_id"] = None if s.raw("aruco_id") is None else s.integer("aruco_id")
    if s.has("aruco_dictionary"):
        name = s.string("aruco_dictionary")
        if not name.startswith("DICT_") or not hasattr(cv2.aruco, name):
            raise ConfigError(s.file, s._key("aruco_dictionary"), f"unknown ArUco dictionary {name!r} (e.g. DICT_4X4_50)")
        kw["aruco_dictionary"] = name
    s.done()
    out = dataclasses.replace(d, **kw)
    if out.markers == "leds" and out.bow is None:
        raise ConfigError(s.file, s._key("bow"), "an LED-marked body needs at least a bow colour")
    return out


def _obstacles(s: Section, colours: dict) -> ObstacleConfig:
    d = ObstacleConfig()
    kw = {"enabled": s.boolean("enabled", d.enabled)}
    if s.has("colours"):
        names = s.items("colours")
        for n in names:
            if not isinstance(n, str) or n not in colours:
                raise ConfigError(s.file, s._key("colours"), f"unknown colour {n!r}; known: {', '.join(sorted(colours))}")
        kw["colours"] = tuple(names)
    for k in ("min_area_m2", "edge_px", "margin_m", "body_margin_m"):
        if s.has(k):
            kw[k] = s.number(k, minimum=0.0)
    kw["fit"] = s.string("fit", d.fit, choices=("moments", "minimal"))
    n = s.integer("every_n_frames", d.every_n_frames)
    if n < 1:
        raise ConfigError(s.file, s._key("every_n_frames"), "expected an integer >= 1")
    kw["every_n_frames"] = n
    s.done()
    return ObstacleConfig(**kw)


_INT_MINIMUM = {"min_hits": 1, "thumbnail_width_px": 16}


def _numbers_into(s: Section, cls):
    kw = {}
    for f in dataclasses.fields(cls):
        if f.name.endswith("_rad"):
            if s.has(f.name) or s.has(f.name[:-4] + "_deg"):
                kw[f.name] = s.angle(f.name[:-4])
        elif s.has(f.name):
            if isinstance(f.default, int) and not isinstance(f.default, bool):
                kw[f.name] = s.integer(f.name)
                least = _INT_MINIMUM.get(f.name, 0)
                if kw[f.name] < least:
                    raise ConfigError(s.file, s._key(f.name), f"expected an integer >= {least}")
            else:
                kw[f.name] = s.number(f.name, minimum=0.0)
    s.done()
    return cls(**kw)
