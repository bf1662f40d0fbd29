"""A folder of "foreign" object meshes for benchmarks: household-like meshes that ship with
pybullet_data but are not its procedural ``random_urdfs`` (a scanned bunny, a duck, a mug, a teddy,
toys, a lego brick, a stone, a torus...), in their own units, some concave, some not watertight.

    python -m bench.experiments.foreign_meshes [OUT_DIR]   # copies them into OUT_DIR/<name>.obj
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from bench.figures import Figures, add_json_argument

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?", default="results/foreign_meshes", help="the folder to fill")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        folder = make_folder(Path(args.out))
        print(folder)
        fig.figures.update(folder=folder, meshes={name: str(folder / f"{name}.obj") for name in MESHES})


if __name__ == "__main__":
    main()
