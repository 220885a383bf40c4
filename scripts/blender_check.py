"""``make test-blender``: Blender imports our BVH and GLB headless and finds the same joint positions.

Exports a data_tiny clip (default: humanoid3d_walk) to BVH (cm) and GLB into a folder, writes the expected
world positions of a few joints at three frames (FK of the clip's rotations, metres, z up), then runs
``blender -b --factory-startup -P scripts/blender_import.py`` on them and prints its comparison. Needs
Blender (Debian: ``apt-get install blender python3-numpy``; the glTF importer needs numpy); optional, not part of ``make test``. Exit code: Blender's
(1 if an error exceeds 1 mm), 3 if Blender is not installed.

    python scripts/blender_check.py [--clip NAME] [--out DIR] [--render]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from egoego_lib.atomic import write_json_atomic
from egoego_lib.conventions import JOINT_INDEX
from egoego_lib.export import export_clip
from egoego_lib.export.common import fk_joints
from egoego_lib.motion import DATA_TINY, MotionClip
from egoego_lib.paths import REPO_ROOT

JOINTS = ("head", "left_wrist", "right_foot", "pelvis")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clip", default="humanoid3d_walk")
    ap.add_argument("--out", type=Path, default=None, help="keep the files here (default: a temp folder)")
    ap.add_argument("--render", action="store_true", help="also render the GLB body to blender_glb.png")
    args = ap.parse_args()
    blender = shutil.which("blender")
    if blender is None:
        print(
            "blender is not installed (Debian: apt-get install blender python3-numpy); nothing checked",
            file=sys.stderr,
        )
        return 3
    folder = args.out or Path(tempfile.mkdtemp(prefix="egoego_blender_"))
    clip = MotionClip.load(DATA_TINY / "clips" / f"{args.clip}.npz")
    export_clip(clip, "bvh", folder / "motion.bvh")
    export_clip(clip, "glb", folder / "motion.glb")
    T = clip.num_frames
    frames = [0, T // 2, T - 1]
    joints = fk_joints(clip)
    expected = {
        "clip": clip.name,
        "joints": list(JOINTS),
        "frames": frames,
        "positions": [{n: joints[f, JOINT_INDEX[n]].tolist() for n in JOINTS} for f in frames],
    }
    write_json_atomic(folder / "expected.json", expected)
    cmd = [blender, "-b", "--factory-startup", "--python-exit-code", "1"]
    cmd += ["-P", str(REPO_ROOT / "scripts" / "blender_import.py"), "--", str(folder)]
    cmd += ["--render"] if args.render else []
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith(("bvh ", "glb", "Blender ", "rendered"))]
    print("\n".join(lines))
    if proc.returncode != 0:
        print(proc.stdout[-3000:], proc.stderr[-3000:], sep="\n", file=sys.stderr)
    result = folder / "blender_result.json"
    if result.exists():
        r = json.loads(result.read_text())
        print(f"{clip.name}: Blender {r['blender']} max error {r['max_error_mm']:.4f} mm (files in {folder})")
    return proc.returncode


if __name__ == "__main__":
    raise SystemExit(main())
