"""The scenario's [road] table: which road, validated key by key (`RoadSpec`, `parse_road`).

    [road]
    type = "flat"        # default: the plane z = 0
    type = "iso8608"     # class = "A".."H" or gd_n0 (m^3, Gd at 0.1 cycles/m), waviness (2),
                         # seed (integer), length (m, 500), coherence ("isotropic" | "independent"
                         # | "identical"), start (m, 0), fade (m, 5)
    type = "bump"        # height (m, 0.05; negative: a pothole), length (m, 0.5), start (m, 10),
                         # tracks ("both" | "left" | "right")
    type = "sine"        # amplitude (m, 0.01), wavelength (m, 10), start (m, 0), length (m, 200),
                         # phase_right (rad, 0: in phase; pi: the tracks in anti-phase), fade (m, 0)
    type = "file"        # file (CSV: distance, height or distance, left, right; relative to the
                         # scenario file), start (m, 0: where the file's distance 0 lies in world x)
    # every type: dx (sampling step, m, 0.05), patch_length (contact-patch length of the
    # enveloping filter, m; default the tire's at its static load), track_width (distance between
    # the two tracks, m; default the car's mean track)

Distances are world x (the car starts with its CG at x = 0, heading +x); the left track lies at
y = +track_width/2, the right at -track_width/2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import VsvdInputError, check_range, did_you_mean
from .iso8608 import CLASSES, COHERENCE, WAVINESS

TYPES = ("flat", "iso8608", "bump", "sine", "file")
TRACKS = ("both", "left", "right")
_COMMON = ("type", "dx", "patch_length", "track_width")
_KEYS = {
    "flat": (),
    "iso8608": ("class", "gd_n0", "waviness", "seed", "length", "coherence", "start", "fade"),
    "bump": ("height", "length", "start", "tracks"),
    "sine": ("amplitude", "wavelength", "start", "length", "phase_right", "fade"),
    "file": ("file", "start"),
}
_DEFAULT_LENGTH = {"iso8608": 500.0, "bump": 0.5, "sine": 200.0}
_DEFAULT_START = {"bump": 10.0}
_DEFAULT_FADE = {"iso8608": 5.0}
DX = 0.05
"""Default sampling step of a road, m: 20 samples a metre, 7 per the shortest ISO 8608 wave (0.35 m)."""
MAX_SAMPLES = 20_000_000
"""Largest road grid, samples per track (160 MB for the two tracks)."""


@dataclass(frozen=True, kw_only=True)
class RoadSpec:
    """A road as the scenario states it (module docstring); `vsvd_mj.road.surface.build_road` samples it."""

    type: str = "flat"
    road_class: str | None = None
    """ISO 8608 class, A-H (TOML key `class`)."""
    gd_n0: float | None = None
    """Displacement PSD at n0 = 0.1 cycles/m, m^3 (overrides the class's geometric mean)."""
    waviness: float = WAVINESS
    seed: int = 1
    length: float | None = None
    """Length of the profile (iso8608, sine) or of the bump, m; None: the type's default."""
    coherence: str = "isotropic"
    start: float | None = None
    """World x where the profile (or bump) begins, m; None: the type's default."""
    fade: float | None = None
    """Half-cosine fade-in and fade-out length, m; None: the type's default."""
    height: float = 0.05
    tracks: str = "both"
    amplitude: float = 0.01
    wavelength: float = 10.0
    phase_right: float = 0.0
    file: Path | None = None
    dx: float = DX
    patch_length: float | None = None
    track_width: float | None = None
    source: str = "<scenario>"

    def __post_init__(self):
        src = self.source
        _choice(self.type, TYPES, "road.type", src)
        _choice(self.coherence, COHERENCE, "road.coherence", src)
        _choice(self.tracks, TRACKS, "road.tracks", src)
        if self.road_class is not None:
            _choice(self.road_class, tuple(CLASSES), "road.class", src)
        if self.type == "iso8608" and self.road_class is None and self.gd_n0 is None:
            raise VsvdInputError("an iso8608 road needs `class` (A-H) or `gd_n0` (m^3)", source=src, key="road.class")
        if self.gd_n0 is not None:
            check_range(self.gd_n0, 0.0, 1.0, lo_open=True, key="road.gd_n0", source=src, unit="m^3")
        check_range(self.waviness, 0.5, 4.0, key="road.waviness", source=src)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise VsvdInputError(f"{self.seed!r} is not an integer >= 0", source=src, key="road.seed")
        check_range(self.dx, 1e-3, 1.0, key="road.dx", source=src, unit="m")
        if self.length is not None:
            check_range(self.length, 0.0, None, lo_open=True, key="road.length", source=src, unit="m")
            if self.type in ("iso8608", "sine") and self.length / self.dx > MAX_SAMPLES:
                raise VsvdInputError(f"{self.length:g} m at dx = {self.dx:g} m is more than {MAX_SAMPLES} samples",
                                     source=src, key="road.length")
        if self.type == "iso8608" and self.road_length < 1.0 / 0.011:
            check_range(self.road_length, 1.0 / 0.011, None, key="road.length", source=src,
                        unit="m (the longest ISO 8608 wave, 1/0.011 cycles/m)")
        if self.start is not None:
            check_range(self.start, -1e6, 1e6, key="road.start", source=src, unit="m")
        if self.fade is not None:
            check_range(self.fade, 0.0, None, key="road.fade", source=src, unit="m")
        check_range(self.height, -0.5, 0.5, key="road.height", source=src, unit="m")
        check_range(self.amplitude, 0.0, 0.5, key="road.amplitude", source=src, unit="m")
        check_range(self.wavelength, 2 * self.dx, None, key="road.wavelength", source=src,
                    unit="m (at least two samples of road.dx)")
        check_range(self.phase_right, -2 * math.pi, 2 * math.pi, key="road.phase_right", source=src, unit="rad")
        if self.patch_length is not None:
            check_range(self.patch_length, 0.0, 1.0, key="road.patch_length", source=src, unit="m")
        if self.track_width is not None:
            check_range(self.track_width, 0.0, 10.0, lo_open=True, key="road.track_width", source=src, unit="m")
        if self.type == "file" and self.file is None:
            raise VsvdInputError("a file road needs `file` (CSV of distance and heights)", source=src, key="road.file")

    @property
    def flat(self) -> bool:
        return self.type == "flat"

    @property
    def road_length(self) -> float:
        return self.length if self.length is not None else _DEFAULT_LENGTH.get(self.type, 0.0)

    @property
    def road_start(self) -> float:
        return self.start if self.start is not None else _DEFAULT_START.get(self.type, 0.0)

    @property
    def road_fade(self) -> float:
        return self.fade if self.fade is not None else _DEFAULT_FADE.get(self.type, 0.0)

    @property
    def level(self) -> float:
        """Gd(n0) of an iso8608 road, m^3: gd_n0 if given, else the class's geometric mean."""
        if self.gd_n0 is not None:
            return self.gd_n0
        return CLASSES[self.road_class or "A"][1]


def _choice(value, choices, key, source):
    if not isinstance(value, str) or value not in choices:
        raise VsvdInputError(f"{value!r} is not one of {list(choices)}" + did_you_mean(str(value), choices),
                             source=source, key=key)


def _number(v, key, source):
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise VsvdInputError(f"{v!r} is not a finite number", source=source, key=key)
    try:
        f = float(v)
    except OverflowError:  # an integer beyond any float (TOML integers are unbounded)
        raise VsvdInputError(f"{v!r} is not a finite number", source=source, key=key) from None
    if not math.isfinite(f):
        raise VsvdInputError(f"{v!r} is not a finite number", source=source, key=key)
    return f


def parse_road(table, *, source: str, base: Path | None) -> RoadSpec:
    """RoadSpec from the scenario's [road] table (a dict); one clear error per bad key."""
    if not isinstance(table, dict):
        raise VsvdInputError(f"must be a table ([road]), got {table!r}", source=source, key="road")
    kind = table.get("type", "flat")
    _choice(kind, TYPES, "road.type", source)
    allowed = (*_COMMON, *_KEYS[kind])
    kw: dict = {"type": kind, "source": source}
    for k, v in table.items():
        if k not in allowed:
            raise VsvdInputError(f"unknown key {k!r} for a {kind} road; allowed: {sorted(allowed)}"
                                 + did_you_mean(k, allowed), source=source, key=f"road.{k}")
        key = f"road.{k}"
        if k == "type":
            continue
        if k in ("class", "coherence", "tracks"):
            if not isinstance(v, str):
                raise VsvdInputError(f"{v!r} is not a string", source=source, key=key)
            kw["road_class" if k == "class" else k] = v
        elif k == "seed":
            if isinstance(v, bool) or not isinstance(v, int):
                raise VsvdInputError(f"{v!r} is not an integer", source=source, key=key)
            kw["seed"] = v
        elif k == "file":
            if not isinstance(v, str):
                raise VsvdInputError(f"{v!r} is not a path string", source=source, key=key)
            p = Path(v)
            kw["file"] = p if p.is_absolute() else (base or Path.cwd()) / p
        else:
            kw[k] = _number(v, key, source)
    return RoadSpec(**kw)
