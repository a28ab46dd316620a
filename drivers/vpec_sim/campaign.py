"""``vpec data synth``: the paper's capture campaign in the simulated rig, as VPEC sequences.

The paper hand-drives each gripper onto a Sensel Morph under four cameras in three classes of
action, *make contact*, *slide* and *close gripper*, plus *no contact* just above the surface,
across force levels, operator speeds, approach angles and three lightings, and holds out 20% of
the sequences. Here the simulated robot performs the same actions: each sequence is one
(action, force level, speed, lighting) combination with a random start pose, repeated contacts
at varied positions and wrist angles, recorded by the rig's four cameras and the virtual sensor.
Sequences are independent, so they run in parallel worker processes, and a campaign stopped
half-way resumes where it left off.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from vpec_sim.imaging import IMAGING_CHOICES
from vpec_sim.scene import CUES, Scene
from vpec_sim.views import POSES, SURFACES, draw_cameras, draw_look
from vpec_skills.data.journal import write_json_atomic
from vpec_skills.data.sequence import (
    CameraCalibration,
    SequenceReader,
    SequenceWriter,
    is_recording,
    is_sequence,
)
from vpec_skills.errors import InvalidInputError
from vpec_skills.types import GRIPPERS, check_gripper
from vpec_skills.utils import progress

ACTIONS = ("make-contact", "slide", "close-gripper", "no-contact")
FORCE_LEVELS = ("light", "medium", "hard")
SPEEDS = ("slow", "fast")
LIGHTINGS = ("both", "left", "right")
SPLIT_FILE = "split.json"

DEPTH_M: dict[str, dict[str, tuple[float, float]]] = {
    "tendon": {"light": (0.0008, 0.003), "medium": (0.003, 0.008), "hard": (0.008, 0.015)},
    "pneumatic": {"light": (0.0008, 0.003), "medium": (0.003, 0.008), "hard": (0.008, 0.015)},
}
"""Lift travel past first contact (m) per force level: about 0.5-3, 3-8 and 8-15 N."""

LIFT_SPEED = {"slow": (0.01, 0.025), "fast": (0.04, 0.09)}
PLANAR_SPEED = {"slow": (0.01, 0.02), "fast": (0.03, 0.05)}
WORKSPACE = ((0.07, 0.16), (0.045, 0.085))
"""Where the gripper centre may go over the sensor (x, y ranges in m), so both tips stay on it."""
APPROACH_M = (0.004, 0.015)
"""Default start / between-contact heights above first contact (m): the first campaigns'."""
HOVER_M = (0.002, 0.012)
"""Default no-contact hover heights above first contact (m)."""
MAX_CLEARANCE_M = 0.1

APERTURE_M = {
    "tendon": {"open": (0.035, 0.08), "closed": (0.0, 0.02)},
    "pneumatic": {"open": (0.03, 0.06), "closed": (-0.01, 0.015)},
}
"""Fingertip apertures (m) the operator opens to and closes to."""


@dataclass(frozen=True)
class SequenceSpec:
    """One sequence of the campaign."""

    gripper: str
    index: int
    action: str
    force: str
    speed: str
    lighting: str
    seed: int
    approach_m: tuple[float, float] = APPROACH_M
    hover_m: tuple[float, float] = HOVER_M
    surface: str = "pad"
    poses: str = "rig"
    imaging: str = "off"
    cues: str = "contact"

    @property
    def name(self) -> str:
        """Folder name, VPEC-like: ``tendon/007_slide_hard_fast_left`` (``..._table``,
        ``..._varied`` or ``..._unseen`` when the sensor is drawn as a table)."""
        tail = "" if self.surface == "pad" else f"_{self.surface}"
        return (
            f"{self.gripper}/{self.index:03d}_{self.action}_{self.force}_{self.speed}_"
            f"{self.lighting}{tail}"
        )


@dataclass
class CampaignConfig:
    """A capture campaign.

    Attributes:
        out: the campaign folder (sequences, ``split.json``, ``campaign.json``).
        grippers: which grippers to record.
        sequences: sequences per gripper.
        frames: recorded time steps per sequence (each with every camera).
        stride: control ticks between recorded time steps (30 Hz ticks; 3 -> 10 Hz).
        cameras: how many of the rig's cameras to record.
        width: image width (px).
        height: image height (px).
        workers: parallel worker processes.
        seed: seeds every sequence's randomness.
        test_fraction: fraction of each gripper's sequences held out (the paper: 20%).
        approach_m: range (m) of the heights above first contact that the gripper starts from
            and returns to between episodes; the skills start 3-5 cm up, so a campaign meant
            for closed-loop use should reach that high.
        hover_m: range (m) of the no-contact action's hover heights above first contact.
        surface: how the sensor looks: ``pad`` (the Sensel Morph), ``table`` (drawn as the
            table, colour and texture varied per sequence around the robot experiments'
            table), ``varied`` (textures, colours dark to light and saturated, gloss: the
            training looks of :mod:`vpec_sim.views`) or ``unseen`` (the looks kept for
            evaluation).
        poses: where the cameras stand: ``rig`` (the four fixed cameras), ``varied`` (each
            sequence draws its cameras from :data:`vpec_sim.views.ENVELOPE`, outside the
            reserved sectors) or ``unseen`` (inside them only).
        cues: what drives the tendon lips (:attr:`vpec_sim.scene.Scene.cues`): ``contact``
            (the default the bundled tendon model was trained on) or ``mechanical``.
        imaging: ``off`` (exact renders) or a :mod:`vpec_sim.imaging` profile (``usb``,
            ``realsense``, ``mixed``): each camera of each sequence draws its imaging.
        force_levels: the force levels the sequences cycle through (any of
            :data:`FORCE_LEVELS`, in order); e.g. ``("light",)`` for a campaign of light
            presses only, the ones a model reads worst.
        resume: keep finished sequences already in ``out``.
        show_progress: show a progress bar.
    """

    out: str
    grippers: list[str] = field(default_factory=lambda: list(GRIPPERS))
    sequences: int = 24
    frames: int = 30
    stride: int = 3
    cameras: int = 4
    width: int = 480
    height: int = 384
    workers: int = 1
    seed: int = 0
    test_fraction: float = 0.2
    approach_m: tuple[float, float] = APPROACH_M
    hover_m: tuple[float, float] = HOVER_M
    surface: str = "pad"
    poses: str = "rig"
    imaging: str = "off"
    cues: str = "contact"
    force_levels: tuple[str, ...] = FORCE_LEVELS
    resume: bool = False
    show_progress: bool = True


def check_force_levels(levels: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """``levels`` as a tuple, or :class:`InvalidInputError` naming what is wrong with them."""
    levels = tuple(levels)
    bad = [v for v in levels if v not in FORCE_LEVELS]
    if not levels or bad or len(set(levels)) != len(levels):
        raise InvalidInputError(
            f"--force-levels must be distinct values of {', '.join(FORCE_LEVELS)}, got "
            f"{' '.join(levels) or 'none'}"
        )
    return levels


def plan(cfg: CampaignConfig) -> list[SequenceSpec]:
    """Every sequence of the campaign: the (action, force, speed) combinations in turn, the
    lighting cycling across them, so each action meets every force, speed and lighting. Action
    and force level both change from one sequence to the next, so even the first few sequences
    of a small campaign span the force levels."""
    specs = []
    levels = check_force_levels(cfg.force_levels)
    for gi, g in enumerate(cfg.grippers):
        check_gripper(g)
        for i in range(cfg.sequences):
            action = ACTIONS[i % len(ACTIONS)]
            force = levels[i % len(levels)]
            speed = SPEEDS[(i // (len(ACTIONS) * len(levels))) % len(SPEEDS)]
            lighting = LIGHTINGS[(i // len(ACTIONS)) % len(LIGHTINGS)]
            seed = int(np.random.default_rng([cfg.seed, gi, i]).integers(2**31))
            specs.append(
                SequenceSpec(
                    g,
                    i,
                    action,
                    force,
                    speed,
                    lighting,
                    seed,
                    approach_m=cfg.approach_m,
                    hover_m=cfg.hover_m,
                    surface=cfg.surface,
                    poses=cfg.poses,
                    imaging=cfg.imaging,
                    cues=cfg.cues,
                )
            )
    return specs


def split(specs: list[SequenceSpec], test_fraction: float, seed: int) -> dict[str, list[str]]:
    """Hold out ``test_fraction`` of each gripper's sequences, spread over the actions."""
    out: dict[str, list[str]] = {"train": [], "test": []}
    for g in sorted({s.gripper for s in specs}):
        mine = [s for s in specs if s.gripper == g]
        n_test = min(len(mine), round(test_fraction * len(mine)))
        if test_fraction > 0 and n_test == 0 and len(mine) > 1:
            n_test = 1
        rng = np.random.default_rng([seed, 7, GRIPPERS.index(check_gripper(g))])
        by_action = {a: [s for s in mine if s.action == a] for a in ACTIONS}
        for a in by_action:
            rng.shuffle(by_action[a])  # type: ignore[arg-type]
        test: list[SequenceSpec] = []
        while len(test) < n_test:
            for a in ACTIONS:
                if by_action[a] and len(test) < n_test:
                    test.append(by_action[a].pop())
        names = {s.name for s in test}
        out["test"] += sorted(names)
        out["train"] += sorted(s.name for s in mine if s.name not in names)
    return out


# --------------------------------------------------------------------------- one sequence


@dataclass
class _Move:
    targets: dict[str, float]
    speeds: dict[str, float] = field(default_factory=dict)
    hold: int = 0


def _script(
    spec: SequenceSpec,
    contact_lift: float,
    start: dict[str, float],
    start_xy: tuple[float, float],
    rng: np.random.Generator,
) -> Iterator[_Move]:
    """The moves of one sequence, episode after episode (the caller stops when it has enough).

    ``start`` holds the joints' absolute positions at the start (base and arm move the gripper
    along the surface's x and y).
    """
    ap = APERTURE_M[spec.gripper]
    x, y = start_xy
    base, arm = start["base"], start["arm"]
    while True:
        vz = float(rng.uniform(*LIFT_SPEED[spec.speed]))
        vxy = float(rng.uniform(*PLANAR_SPEED[spec.speed]))
        # Reposition above the sensor with a new approach angle and aperture.
        nx = float(np.clip(x + rng.uniform(-0.03, 0.03), *WORKSPACE[0]))
        ny = float(np.clip(y + rng.uniform(-0.015, 0.015), *WORKSPACE[1]))
        base, arm = base + (nx - x), arm + (ny - y)
        x, y = nx, ny
        above = contact_lift + float(rng.uniform(*spec.approach_m))
        open_ap = float(rng.uniform(*ap["open"]))
        yield _Move(
            {
                "lift": above,
                "base": base,
                "arm": arm,
                "wrist_yaw": float(rng.uniform(-0.7, 0.7)),
                "gripper": open_ap,
            },
            {"lift": 0.1, "base": 0.05, "arm": 0.1, "wrist_yaw": 1.0},
        )
        if spec.action == "no-contact":
            hover = contact_lift + float(rng.uniform(*spec.hover_m))
            yield _Move({"lift": hover}, {"lift": vz}, hold=int(rng.integers(2, 10)))
            dx, dy = rng.uniform(-0.02, 0.02, 2)
            yield _Move(
                {"base": base + float(dx), "arm": arm + float(dy)}, {"base": vxy, "arm": vxy}
            )
            base, arm = base + float(dx), arm + float(dy)
            x, y = x + float(dx), y + float(dy)
            continue
        depth = float(rng.uniform(*DEPTH_M[spec.gripper][spec.force]))
        yield _Move({"lift": contact_lift - depth}, {"lift": vz}, hold=int(rng.integers(6, 20)))
        if spec.action == "slide":
            ang = float(rng.uniform(0, 2 * np.pi))
            dist = float(rng.uniform(0.015, 0.035))
            nx = float(np.clip(x + dist * np.cos(ang), *WORKSPACE[0]))
            ny = float(np.clip(y + dist * np.sin(ang), *WORKSPACE[1]))
            base, arm = base + (nx - x), arm + (ny - y)
            x, y = nx, ny
            yield _Move(
                {"base": base, "arm": arm}, {"base": vxy, "arm": vxy}, hold=int(rng.integers(2, 6))
            )
        elif spec.action == "close-gripper":
            closed = float(rng.uniform(*ap["closed"]))
            yield _Move({"gripper": closed}, hold=int(rng.integers(6, 15)))
        yield _Move({"lift": above}, {"lift": max(vz, 0.05)})


def _surface_overrides(spec: SequenceSpec) -> dict[str, Any]:
    """Scene keys for the sequence's surface; the table look varies colour and texture around
    the robot experiments' table (its own generator, so pad sequences stay as they were)."""
    if spec.surface == "pad":
        return {}
    if spec.surface in ("varied", "unseen"):
        return draw_look(spec.seed, spec.surface)
    rng = np.random.default_rng([spec.seed, 11])
    base = np.array(Scene().table_color)
    color = np.clip(base + rng.uniform(-0.12, 0.06) + rng.uniform(-0.03, 0.03, 3), 0.3, 1.0)
    texture = str(rng.choice(["noise", "noise", "plain", "wood"]))
    return {
        "sensor_look": "table",
        "table": {"color": [float(c) for c in color], "texture": texture},
    }


def record_sequence(
    spec: SequenceSpec,
    path: str | os.PathLike[str],
    frames: int,
    stride: int = 3,
    cameras: int = 4,
    width: int = 480,
    height: int = 384,
) -> dict[str, Any]:
    """Run one sequence in a fresh simulated world and write it as a VPEC sequence."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from vpec_sim.camera import SimCamera
    from vpec_sim.driver import SimDriver
    from vpec_sim.sensor import SimSensor

    rng = np.random.default_rng(spec.seed)
    start_xy = (float(rng.uniform(*WORKSPACE[0])), float(rng.uniform(*WORKSPACE[1])))
    start_h = float(rng.uniform(*spec.approach_m))
    robot = {
        "x": start_xy[0],
        "y": start_xy[1],
        "height": start_h,
        "wrist_yaw": float(rng.uniform(-0.7, 0.7)),
        "gripper": 0.05,
    }
    views: dict[str, Any] = {}
    if spec.poses != "rig":
        drawn = draw_cameras(spec.seed, cameras, spec.poses, width, height)
        views["cameras"] = [{"name": c.name, "pos": list(c.pos), "target": list(c.target),
                             "fovy": c.fovy} for c in drawn]
    driver = SimDriver(
        f"{spec.gripper}_sensor",
        seed=spec.seed,
        lighting=spec.lighting,
        robot=robot,
        cues=spec.cues,
        **_surface_overrides(spec),
        **views,
    )
    driver.connect()
    cams = [
        SimCamera(driver, view=c, width=width, height=height, lighting=spec.lighting,
                  imaging=spec.imaging, imaging_seed=spec.seed)
        for c in range(cameras)
    ]
    sensor = SimSensor(driver)
    start = driver.state().positions
    contact_lift = start["lift"] - start_h
    cals = [_calibration(c, width, height) for c in cams]
    extra = {
        "action": spec.action,
        "force_level": spec.force,
        "speed": spec.speed,
        "lighting": spec.lighting,
        "seed": spec.seed,
        "surface": spec.surface,
        "poses": spec.poses,
        "imaging": spec.imaging,
        "cues": spec.cues,
        "simulated": True,
        "cameras": [c.name for c in cams],
        "camera_specs": views.get("cameras"),
        "camera_imaging": [None if c.imaging is None else asdict(c.imaging.imaging)
                           for c in cams],
        "stride_ticks": stride,
    }
    tmp = Path(path)
    if tmp.exists():
        shutil.rmtree(tmp)
    script = _script(spec, contact_lift, start, start_xy, rng)
    move: _Move | None = None
    hold_left = 0
    forces: list[float] = []
    try:
        with SequenceWriter(tmp, cals, spec.gripper, extra=extra) as w:
            tick = 0
            while w.num_frames < frames:
                st = driver.state()
                if move is None or (not st.moving and hold_left <= 0):
                    move = next(script)
                    if st.faults:
                        driver.clear_faults()
                    for j, v in move.speeds.items():
                        driver.set_speed(j, v)  # type: ignore[arg-type]
                    for j, v in move.targets.items():
                        driver.move_to(j, v)  # type: ignore[arg-type]
                    hold_left = move.hold
                elif not st.moving:
                    hold_left -= 1
                if tick % stride == 0:
                    images = [c.read().image for c in cams]
                    sf = sensor.read()
                    gt = driver.ground_truth()
                    forces.append(sf.force)
                    w.add(
                        images,
                        sf.pressure / 1000.0,
                        driver.sim_time,
                        info={
                            "force_n": sf.force,
                            "gt_force_n": gt.force,
                            "positions": driver.state().positions,
                            "tips_m": np.round(driver.world.tip_positions(), 5).tolist(),
                        },
                    )
                driver.step(1)
                tick += 1
    finally:
        for c in cams:
            c.close()
        driver.close()
    f = np.asarray(forces)
    return {
        "name": spec.name,
        "frames": len(f),
        "max_force_n": float(f.max(initial=0)),
        "contact_fraction": float((f > 0.05).mean()) if len(f) else 0.0,
    }


def _calibration(cam: Any, width: int, height: int) -> CameraCalibration:
    """What the sequence records of a camera: its exact pose, or with imaging the pose and
    the homography and distortion its ChArUco calibration gives."""
    exact = CameraCalibration.from_pose(cam.K, cam.R, cam.t, width, height)
    if cam.imaging is None:
        return exact
    return CameraCalibration(K=cam.K, homography=cam.homography, width=width, height=height,
                             dist=cam.intrinsics.dist, rvec=exact.rvec, tvec=exact.tvec)


def _run_one(args: tuple[SequenceSpec, str, int, int, int, int, int]) -> dict[str, Any]:
    spec, root, frames, stride, cameras, width, height = args
    return record_sequence(spec, Path(root) / spec.name, frames, stride, cameras, width, height)


def run_campaign(cfg: CampaignConfig) -> dict[str, Any]:
    """Record the campaign (in parallel, resumably); returns a summary."""
    if cfg.sequences <= 0 or cfg.frames <= 0:
        raise InvalidInputError("--sequences and --frames must be positive")
    if not 0.0 <= cfg.test_fraction <= 1.0:
        raise InvalidInputError("test_fraction must lie in [0, 1]")
    if not (16 <= cfg.width <= 1920 and 16 <= cfg.height <= 1200):
        raise InvalidInputError(
            f"--width/--height must be within 16-1920 x 16-1200 px, got {cfg.width} x {cfg.height}"
        )
    for flag, value, options in (("--surface", cfg.surface, SURFACES),
                                 ("--poses", cfg.poses, POSES),
                                 ("--imaging", cfg.imaging, IMAGING_CHOICES),
                                 ("--cues", cfg.cues, CUES)):
        if value not in options:
            raise InvalidInputError(
                f"{flag} must be one of {', '.join(options)}, got {value!r}"
            )
    for label, (lo, hi) in (("approach", cfg.approach_m), ("hover", cfg.hover_m)):
        if not (0.0 < lo <= hi <= MAX_CLEARANCE_M):
            raise InvalidInputError(
                f"--{label}-m must be 0 < LO <= HI <= {MAX_CLEARANCE_M} m, got {lo} {hi}"
            )
    specs = plan(cfg)
    root = Path(cfg.out)
    root.mkdir(parents=True, exist_ok=True)
    doc = json.loads(
        json.dumps(
            {
                k: v
                for k, v in asdict(cfg).items()
                if k not in ("out", "resume", "workers", "show_progress")
            }
        )
    )
    camp = root / "campaign.json"
    if cfg.resume and camp.is_file():
        old = json.loads(camp.read_text())
        defaults = {"approach_m": list(APPROACH_M), "hover_m": list(HOVER_M), "surface": "pad",
                    "force_levels": list(FORCE_LEVELS), "poses": "rig", "imaging": "off",
                    "cues": "contact"}
        if {**defaults, **old.get("config", {})} != doc:
            raise InvalidInputError(
                f"{root} was recorded with other settings ({old.get('config')}); "
                "resume with the same --gripper/--sequences/--frames/--seed or use a new --out"
            )
    elif not cfg.resume and any(is_sequence(root / s.name) for s in specs):
        raise InvalidInputError(f"{root} already holds sequences; pass --resume or a new --out")
    write_json_atomic(
        camp,
        {
            "config": doc,
            "actions": ACTIONS,
            "force_levels": list(cfg.force_levels),
            "speeds": SPEEDS,
            "lightings": LIGHTINGS,
        },
    )
    sp = split(specs, cfg.test_fraction, cfg.seed)
    write_json_atomic(root / SPLIT_FILE, sp)
    todo = [s for s in specs if not (cfg.resume and is_sequence(root / s.name))]
    done = len(specs) - len(todo)
    results: list[dict[str, Any]] = []
    bar = progress(
        total=len(specs),
        initial=done,
        desc="synth",
        unit="seq",
        disable=None if cfg.show_progress else True,
    )
    jobs = [
        (s, str(root), cfg.frames, cfg.stride, cfg.cameras, cfg.width, cfg.height) for s in todo
    ]
    try:
        if cfg.workers <= 1:
            for j in jobs:
                results.append(_run_one(j))
                bar.update(1)
        else:
            with ProcessPoolExecutor(cfg.workers, mp_context=get_context("spawn")) as ex:
                futs = [ex.submit(_run_one, j) for j in jobs]
                for fut in as_completed(futs):
                    results.append(fut.result())
                    bar.update(1)
    finally:
        bar.close()
    return {
        "out": str(root),
        "sequences": len(specs),
        "recorded": len(results),
        "skipped": done,
        "train": len(sp["train"]),
        "test": len(sp["test"]),
        "frames_per_sequence": cfg.frames,
        "cameras": cfg.cameras,
        "results": sorted(results, key=lambda r: r["name"]),
    }


def campaign_info(root: str | os.PathLike[str]) -> dict[str, Any]:
    """What a campaign folder holds: sequences and frames per gripper and split part.

    ``unfinished`` names the sequences whose recording was killed (``--resume`` redoes them).
    """
    r = Path(root)
    sp = json.loads((r / SPLIT_FILE).read_text()) if (r / SPLIT_FILE).is_file() else {}
    rows: dict[str, dict[str, int]] = {}
    unfinished = []
    for part in ("train", "test"):
        for name in sp.get(part, []):
            if not is_sequence(r / name):
                if is_recording(r / name):
                    unfinished.append(name)
                continue
            rd = SequenceReader(r / name)
            row = rows.setdefault(
                f"{rd.gripper}/{part}", {"sequences": 0, "frames": 0, "images": 0}
            )
            row["sequences"] += 1
            row["frames"] += rd.num_frames
            row["images"] += rd.num_frames * rd.num_cameras
    return {"out": str(r), "parts": rows, "unfinished": unfinished}


def add_look_flags(parser: argparse.ArgumentParser) -> None:
    """The flags that set how a campaign's sequences look and move: heights and surface.

    They default to None, so a caller can tell a flag given from one left out
    (:func:`given_look_flags`); :func:`look_kwargs` fills in the defaults.
    """
    for flag, default, what in (
        ("--approach-m", APPROACH_M, "start and between-episode heights"),
        ("--hover-m", HOVER_M, "no-contact hover heights"),
    ):
        parser.add_argument(
            flag,
            type=float,
            nargs=2,
            metavar=("LO", "HI"),
            help=f"{what} above first contact (m; default {default[0]} {default[1]})",
        )
    parser.add_argument(
        "--surface",
        choices=SURFACES,
        help="draw the sensor as its pad (default), as the table (colour and texture varied), "
        "or as a table drawn from the training looks (varied) or the evaluation looks (unseen)",
    )
    parser.add_argument(
        "--poses",
        choices=POSES,
        help="the rig's four cameras (default), or cameras drawn per sequence from the view "
        "envelope outside (varied) or inside (unseen) the sectors kept for evaluation",
    )
    parser.add_argument(
        "--imaging",
        choices=IMAGING_CHOICES,
        help="exact renders (off, default) or a real camera's imaging: lens and "
        "undistortion, exposure and white-balance drift, noise, JPEG, motion blur, and the "
        "homography of a ChArUco calibration (usb, realsense, or mixed per camera)",
    )
    parser.add_argument(
        "--cues",
        choices=CUES,
        help="what drives the tendon cups' lips: the cup's contact force (default, what the "
        "bundled tendon model was trained on) or the finger's flexure (mechanical); every "
        "other cue is mechanical",
    )


LOOK_FLAGS = {"approach_m": "--approach-m", "hover_m": "--hover-m", "surface": "--surface",
              "poses": "--poses", "imaging": "--imaging", "cues": "--cues"}
"""The attribute of each of :func:`add_look_flags`' flags, and the flag."""


def given_look_flags(args: argparse.Namespace) -> list[str]:
    """The look flags given on the command line."""
    return [flag for key, flag in LOOK_FLAGS.items() if getattr(args, key, None) is not None]


def look_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """:class:`CampaignConfig` keywords from :func:`add_look_flags`' flags, defaults filled in."""
    approach = args.approach_m if args.approach_m is not None else APPROACH_M
    hover = args.hover_m if args.hover_m is not None else HOVER_M
    return {
        "approach_m": (float(approach[0]), float(approach[1])),
        "hover_m": (float(hover[0]), float(hover[1])),
        "surface": args.surface if args.surface is not None else "pad",
        "poses": getattr(args, "poses", None) or "rig",
        "imaging": getattr(args, "imaging", None) or "off",
        "cues": getattr(args, "cues", None) or "contact",
    }


UNSEEN = {"poses": "unseen", "surface": "unseen", "imaging": "mixed"}
"""The look of ``vpec evaluate --views unseen``: reserved poses and looks, imaging on."""


def view_kwargs(views: str, args: argparse.Namespace) -> dict[str, Any]:
    """The look keywords of ``views`` (rig or unseen) beside the given look flags; refuses
    a flag that ``unseen`` sets itself."""
    look = look_kwargs(args)
    if views == "rig":
        return look
    if views != "unseen":
        raise InvalidInputError(f"views must be rig or unseen, got {views!r}")
    clash = [LOOK_FLAGS[k] for k in UNSEEN if getattr(args, k, None) is not None]
    if clash:
        raise InvalidInputError(f"--views unseen sets {', '.join(clash)} itself; drop them")
    return {**look, **UNSEEN}
