#!/usr/bin/env python3
"""Bad-input check of the command-line tools: mutated copies of valid input files.

For each kind of file a user hands to `spraycell` or `gfs` (scan metadata, poses, NPY and
PNG frames, calibration and model files, design meshes, PLY clouds, URDF, scene, scenario
and sweep files, profiles, reference captures), this builds a valid example, then runs the
tool on many copies of it with one mutation each: a number replaced by NaN, infinity, zero,
a negative or a huge value; a line dropped or repeated; the file truncated; bytes flipped.
Every run must end with success or with a clean error (exit status 1, `error: ...`): a
panic (status 101), a signal or a run past the time limit counts as a failure, and its
input is kept under OUT/failures/ to reproduce it.

    cargo build --release --bin spraycell --bin gfs
    python3 tests/mutation/mutate.py --cases 100 --out /tmp/mutation

Needs only the Python standard library; the reference captures are read from
../shared/reference-data when it is there (or --reference-data). Not part of CI (a few
minutes per hundred cases and kind); RESULTS.md, "Bad input", gives the last run.
"""

import argparse
import json
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
NUMBER = re.compile(rb"-?\d+(\.\d+)?([eE][-+]?\d+)?")
# The kinds whose tool goes on working after reading: stopped at their time limit.
LONG_RUNNING = {"scenario file"}
BAD_NUMBERS = [b"nan", b"inf", b"-inf", b"-1", b"0", b"0.0", b"-0.5", b"3", b"1e308", b"-1e308",
               b"1e-320", b"99999999999", b"4294967296", b"18446744073709551616"]


def mutate_text(data: bytes, rng: random.Random) -> bytes:
    """One mutation of a text file: a number, a line, the length or a few bytes."""
    kind = rng.randrange(7)
    numbers = list(NUMBER.finditer(data))
    if kind <= 2 and numbers:
        m = rng.choice(numbers)
        return data[:m.start()] + rng.choice(BAD_NUMBERS) + data[m.end():]
    lines = data.split(b"\n")
    if kind == 3 and len(lines) > 1:
        del lines[rng.randrange(len(lines))]
        return b"\n".join(lines)
    if kind == 4:
        return data[:rng.randrange(len(data) + 1)]
    if kind == 5 and len(lines) > 1:
        lines.insert(rng.randrange(len(lines)), lines[rng.randrange(len(lines))])
        return b"\n".join(lines)
    return flip(data, rng, rng.randrange(1, 4), len(data))


def mutate_binary(data: bytes, rng: random.Random) -> bytes:
    """One mutation of a binary file: truncated, header bytes, body bytes, or extended."""
    kind = rng.randrange(4)
    if kind == 0:
        return data[:rng.randrange(len(data) + 1)]
    if kind == 1:
        return flip(data, rng, rng.randrange(1, 4), min(len(data), 200))
    if kind == 2:
        return flip(data, rng, rng.randrange(1, 50), len(data))
    return data + bytes(rng.randrange(256) for _ in range(rng.randrange(1, 100)))


def flip(data: bytes, rng: random.Random, count: int, within: int) -> bytes:
    b = bytearray(data)
    for _ in range(count):
        if within:
            b[rng.randrange(within)] = rng.randrange(256)
    return bytes(b)


def npy(path: Path, descr: str, width: int, height: int, data: bytes) -> None:
    """Writes a 2-D NPY array (version 1.0) without numpy."""
    header = "{'descr': '%s', 'fortran_order': False, 'shape': (%d, %d), }" % (descr, height, width)
    header += " " * (118 - len(header)) + "\n"
    path.write_bytes(b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode() + data)


def run(cmd, cwd, timeout):
    try:
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", b""
    if p.returncode not in (0, 1) or b"panicked" in p.stderr:
        return f"failure (exit status {p.returncode})", p.stderr
    return ("ok" if p.returncode == 0 else "error"), p.stderr


def build_templates(root: Path, bins: Path, reference: Path):
    """Valid inputs, one folder per tool invocation, and the targets to mutate in each."""
    spraycell, gfs = str(bins / "spraycell"), str(bins / "gfs")
    render = root / "render"
    subprocess.run([spraycell, "render", str(REPO / "scenarios/scenes/step_edge.toml"), "--out", str(render)],
                   check=True, capture_output=True)
    meta = json.loads((render / "meta.json").read_text())
    pose = meta.pop("pose")
    meta["camera_id"] = "cam0"

    # A camera scan with an averaged depth image, and one with raw frames.
    thick = root / "thickness"
    (thick / "scan0").mkdir(parents=True)
    for name in ("depth.npy", "intensity.npy"):
        shutil.copy(render / name, thick / "scan0" / name)
    (thick / "scan0/meta.json").write_text(json.dumps(meta, indent=1))
    position_mm = [1000 * v for v in pose["position_m"]]
    (thick / "scan0/pose.json").write_text(json.dumps({"position_mm": position_mm, "quaternion_wxyz": pose["quaternion_wxyz"]}))
    (thick / "design.obj").write_text("v -0.3 -0.3 0\nv 0.3 -0.3 0\nv 0.3 0.3 0\nv -0.3 0.3 0\nf 1 2 3\nf 1 3 4\n")
    identity = {"position_m": [0, 0, 0], "quaternion_wxyz": [1, 0, 0, 0]}
    (thick / "hand_eye.json").write_text(json.dumps({
        "format": "spraycell-gfs-calibration", "version": 2, "kind": "hand_eye", "camera_id": "cam0",
        "created_by": "tests/mutation", "report": None,
        "model": {"tool0_from_camera": identity, "rms_residual_m": 0.0, "max_residual_m": 0.0,
                  "translation_sigma_m": [0, 0, 0], "rotation_sigma_rad": [0, 0, 0], "observations": 0,
                  "target_base_m": []}}, indent=1))
    thickness = [gfs, "thickness", "--scan", "scan0", "--design", "design.obj", "--low", "-5", "--high", "5",
                 "--out", "o", "--calibration", "hand_eye.json"]
    raw = root / "raw"
    shutil.copytree(thick, raw)
    (raw / "scan0/depth.npy").unlink()
    (raw / "scan0/intensity.npy").unlink()
    for i in range(3):
        for channel in ("depth_c16", "intensity", "confidence"):
            shutil.copy(render / "raw_depth_c16.npy", raw / f"scan0/frame_{i:02}_{channel}.npy")

    # A georeferenced cloud: the thickness check's own output, on the same design.
    cloud = root / "cloud"
    cloud.mkdir()
    subprocess.run(thickness, cwd=thick, check=True, capture_output=True)
    shutil.copy(thick / "o/thickness.ply", cloud / "cloud.ply")
    shutil.copy(thick / "design.obj", cloud / "design.obj")
    shutil.rmtree(thick / "o")
    cloud_cmd = [gfs, "thickness", "--scan", "cloud.ply", "--design", "design.obj", "--low", "-5", "--high", "5", "--out", "o"]

    # A surface model trained on the scan, half of it labelled undesired.
    model = root / "model"
    (model / "img0").mkdir(parents=True)
    shutil.copy(render / "depth.npy", model / "img0/depth.npy")
    shutil.copy(render / "intensity.npy", model / "img0/reflectance.npy")
    shutil.copy(thick / "scan0/meta.json", model / "img0/meta.json")
    w, h = meta["width"], meta["height"]
    npy(model / "labels.npy", "|u1", w, h, bytes(1 if x < w // 2 else 2 for _ in range(h) for x in range(w)))
    def train_to(out, *extra):
        return [gfs, "train", "--step", "I", "--images", "img0", "--labels", "labels.npy", "--out", out, *extra]
    # The model that classify reads (a full search); the mutated labels train a quick one.
    subprocess.run(train_to("model.json"), cwd=model, check=True, capture_output=True)
    train = train_to("m.json", "--iterations", "1")
    classify = [gfs, "classify", "--model", "model.json", "--depth", "img0/depth.npy", "--reflectance",
                "img0/reflectance.npy", "--meta", "img0/meta.json", "--out", "o"]

    # A run's export, as a real cell's files: scans, calibration files, a trained model.
    export = root / "export"
    subprocess.run([spraycell, "run", "--out", str(export), "--set", "outputs.scans=true", "--set", 'strategy.steps=["I"]',
                    "--set", "scan.frames=5", "--set", "classifiers.manual_samples=6", "--set", "classifiers.search_iterations=1",
                    "--set", "outputs.maps=false", "--set", "outputs.clouds=false"], check=True, capture_output=True)
    views = sorted(str(p.relative_to(export)) for p in (export / "scan_I_0").iterdir())
    calibrations = sorted(str(p.relative_to(export)) for p in (export / "calibration").iterdir())
    surface = [gfs, "surface", "--scan", *views, "--design", "design_gfrc.stl", "--model", "models/classifier_I.json",
               "--calibration", *calibrations, "--cell-mm", "5", "--wet", "--out", "o"]
    export_thickness = [gfs, "thickness", "--scan", *views, "--design", "design_gfrc.stl", "--calibration", *calibrations,
                        "--low", "-2", "--high", "4", "--cell-mm", "5", "--wet", "--out", "o"]

    # The same export as the camera delivered it (raw frames), checked with the multipath
    # correction, which reads each view's modulation frequencies from its meta.json.
    frames = root / "export_frames"
    subprocess.run([spraycell, "run", "--out", str(frames), "--set", "outputs.scans=true", "--set", "outputs.scan_frames=true",
                    "--set", "gfs.multipath_correction=true", "--set", 'strategy.steps=["I"]', "--set", "scan.frames=3",
                    "--set", "classifiers.manual_samples=6", "--set", "classifiers.search_iterations=1",
                    "--set", "outputs.maps=false", "--set", "outputs.clouds=false"], check=True, capture_output=True)
    frame_views = sorted(str(p.relative_to(frames)) for p in (frames / "scan_I_0").iterdir())
    frames_thickness = [gfs, "thickness", "--scan", *frame_views, "--design", "design_gfrc.stl", "--calibration", *calibrations,
                        "--low", "-2", "--high", "4", "--cell-mm", "5", "--wet", "--multipath-correction", "--out", "o"]

    # Robot, scene, scenario and sweep files from the repository.
    files = root / "files"
    files.mkdir()
    shutil.copy(REPO / "robots/urdf/irb4600_60_205.urdf", files / "robot.urdf")
    shutil.copy(REPO / "scenarios/scenes/step_edge.toml", files / "scene.toml")
    shutil.copy(REPO / "scenarios/quickstart.toml", files / "scenario.toml")
    sweep = (REPO / "scenarios/sweeps/speed_standoff.toml").read_text()
    sweep = re.sub(r'(?m)^base = .*$', f'base = "{REPO / "scenarios/thickness_convergence_irregular.toml"}"', sweep)
    (files / "sweep.toml").write_text(sweep)
    urdf = ["--urdf", "robot.urdf"]

    # (name, folder, file to mutate, binary?, command, time limit in s). A run past its
    # limit is a hang, except for the scenario, whose run that reads cleanly goes on for
    # minutes: only its first seconds are checked (`LONG_RUNNING`).
    targets = [
        ("scan meta.json", thick, "scan0/meta.json", False, thickness, 30),
        ("scan pose.json", thick, "scan0/pose.json", False, thickness, 30),
        ("scan depth.npy", thick, "scan0/depth.npy", True, thickness, 30),
        ("hand-eye calibration", thick, "hand_eye.json", False, thickness, 30),
        ("design OBJ", thick, "design.obj", False, thickness, 30),
        ("raw depth frame", raw, "scan0/frame_01_depth_c16.npy", True, thickness, 30),
        ("raw intensity frame", raw, "scan0/frame_00_intensity.npy", True, thickness, 30),
        ("PLY cloud", cloud, "cloud.ply", True, cloud_cmd, 30),
        ("surface model", model, "model.json", False, classify, 60),
        ("reflectance image", model, "img0/reflectance.npy", True, classify, 60),
        ("label image", model, "labels.npy", True, train, 60),
        ("exported intensity", export, "scan_I_0/view_000_cam0/intensity.npy", True, surface, 60),
        ("exported depth uncertainty", export, "scan_I_0/view_000_cam0/depth_sigma.npy", True, export_thickness, 60),
        ("reflectance calibration", export, "calibration/reflectance_cam0.json", False, surface, 60),
        ("deposition calibration", export, "calibration/deposition.json", False, export_thickness, 60),
        ("exported model", export, "models/classifier_I.json", False, surface, 60),
        ("exported raw depth frame", frames, "scan_I_0/view_000_cam0/frame_01_depth_c16.npy", True, frames_thickness, 60),
        ("exported meta.json (multipath)", frames, "scan_I_0/view_000_cam0/meta.json", False, frames_thickness, 60),
        ("URDF (fk)", files, "robot.urdf", False, [spraycell, "robot", "fk", "--joints", "0.1,0.2,0.3,0.4,0.5,0.6"] + urdf, 30),
        ("URDF (ik)", files, "robot.urdf", False, [spraycell, "robot", "ik", "--position", "1.5,0,1", "--quaternion", "0,1,0,0"] + urdf, 30),
        ("scene file", files, "scene.toml", False, [spraycell, "render", "scene.toml", "--out", "o"], 60),
        ("scenario file", files, "scenario.toml", False, [spraycell, "run", "scenario.toml", "--out", "o"], 8),
        ("sweep file", files, "sweep.toml", False, [spraycell, "sweep", "plan", "sweep.toml", "--out", "o", "--shards", "3"], 30),
    ]
    if reference.is_dir():
        ref = root / "reference"
        shutil.copytree(reference, ref)
        for p in ref.rglob("*"):
            p.chmod(0o755 if p.is_dir() else 0o644)
        validate = [spraycell, "validate", "--reference-data", ".", "--out", "o"]
        targets += [
            ("Dektak profile", ref, "dektak-profile/dektak-1.csv", False, [gfs, "roughness", "--profile", "dektak-profile/dektak-1.csv"], 30),
            ("CAPTIF profile", ref, "captif-road-texture/20211011_aylesbury_dec_station_0.dat", False,
             [gfs, "roughness", "--mpd", "--profile", "captif-road-texture/20211011_aylesbury_dec_station_0.dat"], 30),
            ("Azure depth PNG", ref, "azure-kinect-plane/collect_depth16-0.png", True, validate, 120),
            ("ADI raw frame", ref, "adi-adtf3175-frames/frame_mode3.bin", True, validate, 120),
        ]
    return targets


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", type=Path, default=REPO / "target/release", help="folder of the release binaries")
    ap.add_argument("--cases", type=int, default=100, help="mutated copies per kind of file")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, required=True, help="work folder (failures are kept in OUT/failures)")
    ap.add_argument("--reference-data", type=Path, default=REPO.parent / "shared/reference-data")
    ap.add_argument("--only", action="append", default=[], metavar="TEXT",
                    help="only the kinds of file whose name contains TEXT (repeatable; default: all)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    templates = Path(tempfile.mkdtemp(prefix="templates_", dir=args.out))
    failures = 0
    for name, folder, target, binary, cmd, timeout in build_templates(templates, args.bin, args.reference_data):
        if args.only and not any(text in name for text in args.only):
            continue
        rng = random.Random(f"{args.seed}/{name}")
        original = (folder / target).read_bytes()
        # The unmutated input must pass (the scenario may only run out of time): otherwise
        # every mutation would fail on what the template lacks.
        status, stderr = run(cmd, folder, timeout)
        if not (status == "ok" or (status == "timeout" and name in LONG_RUNNING)):
            print(f"{name}: the valid input gives {status}: {stderr.decode(errors='replace')[-400:]}")
            return 2
        shutil.rmtree(folder / "o", ignore_errors=True)
        counts = {}
        for case in range(args.cases):
            work = Path(tempfile.mkdtemp(prefix="case_", dir=args.out))
            shutil.copytree(folder, work, dirs_exist_ok=True)
            (work / target).write_bytes((mutate_binary if binary else mutate_text)(original, rng))
            status, stderr = run(cmd, work, timeout)
            counts[status.split()[0]] = counts.get(status.split()[0], 0) + 1
            if status.startswith("failure") or (status == "timeout" and name not in LONG_RUNNING):
                failures += 1
                keep = args.out / "failures" / f"{name.replace(' ', '_')}_{case}"
                shutil.copytree(work, keep, dirs_exist_ok=True)
                print(f"{name} case {case}: {status}, input kept in {keep}\n{stderr.decode(errors='replace')[-800:]}")
            shutil.rmtree(work)
        print(f"{name}: {args.cases} cases, " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())), flush=True)
    shutil.rmtree(templates)
    print("no failures" if failures == 0 else f"{failures} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
