"""A folder of "foreign" object meshes for benchmarks: household-like meshes that ship with
pybullet_data but are not its procedural ``random_urdfs`` (a scanned bunny, a duck, a mug, a teddy,
toys, a lego brick, a stone, a torus...), in their own units, some concave, some not watertight.

    python bench/foreign_meshes.py OUT_DIR       # copies them into OUT_DIR/<name>.obj
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

MESHES = {
    "bunny": "bunny.obj",  # a 3D scan (Stanford bunny), open
    "duck": "duck.obj",
    "mug": "objects/mug.obj",
    "teddy": "teddy2_VHACD_CHs.obj",
    "lego": "lego/lego.obj",
    "stone": "stone.obj",
    "torus": "torus/torus_textured.obj",
    "soccerball": "soccerball.obj",
    "jenga": "jenga/jenga.obj",
    "domino": "domino/domino.obj",
    "prism": "toys/prism.obj",
    "toy_cylinder": "toys/cylinder.obj",
    "shape_sorter": "toys/shape_sorter.obj",
    "concave_box": "toys/concave_box.obj",
    "cone": "racecar/meshes/cone.obj",
    "hip_motor": "laikago/hip_motor_lores.obj",
}


def make_folder(out: Path) -> Path:
    import pybullet_data

    src = Path(pybullet_data.getDataPath())
    out.mkdir(parents=True, exist_ok=True)
    for name, rel in MESHES.items():
        dst = out / f"{name}.obj"
        if not dst.exists():
            shutil.copyfile(src / rel, dst)
    return out


if __name__ == "__main__":
    print(make_folder(Path(sys.argv[1] if len(sys.argv) > 1 else "results/foreign_meshes")))
