"""A pipe client that replies with 6-DOF world-frame grasps (as VGN/GIGA do): the closest depth
return of the primary view, deprojected with its intrinsics and camera pose, grasped 1 cm below the
surface along a world approach tilted ``TILT_DEG`` from straight down, jaws across world x."""

import array
import math

from benchbin.wire.pipe_client import serve

TILT_DEG = 20.0


def plan(request, payload):
    view = request["views"][0]
    d, k, T = view["depth"], view["intrinsics"], view["camera_pose"]
    T = T or [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0]]  # no pose: answer in the camera frame anyway
    depth = array.array("f", payload[d["offset"] : d["offset"] + d["nbytes"]])
    m = request["segmask"]
    mask = payload[m["offset"] : m["offset"] + m["nbytes"]] if m else None
    best = min(
        (i for i, z in enumerate(depth) if z > 0 and (mask is None or mask[i])), key=lambda i: depth[i], default=None
    )
    if best is None:
        return {"grasp": None, "reason": "nothing in the segmask"}
    u, v, z = best % d["shape"][1], best // d["shape"][1], depth[best]
    p = [(u - k["cx"]) * z / k["fx"], (v - k["cy"]) * z / k["fy"], z]
    w = [sum(T[r][c] * p[c] for c in range(3)) + T[r][3] for r in range(3)]
    t = math.radians(TILT_DEG)
    approach = [0.0, math.sin(t), -math.cos(t)]  # tilted in the y-z plane, so the x axis stays perpendicular
    centre = [w[0], w[1] + 0.01 * approach[1], w[2] + 0.01 * approach[2]]
    return {"grasp": {"center_m": centre, "axis": [1.0, 0.0, 0.0], "approach": approach, "width_m": 0.05}, "q": 0.7}


class WorldGrasps:
    """The handler of ``serve``: a version-1 hello, then ``plan``."""

    def hello(self, request):
        return {"version": 1, "name": "world-grasps"}

    def plan(self, request, payload):
        return plan(request, payload)


def main():
    serve(WorldGrasps())


if __name__ == "__main__":
    main()
