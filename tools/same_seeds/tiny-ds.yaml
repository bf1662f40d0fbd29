benchbin: 1
name: seeds-ds20
seed: 4
objects: {set: primitives, names: [box_30x40x60, cylinder_r20_h40]}
dataset: {kind: dexnet-2.0, max_poses: 2, cameras_per_pose: 2, pose_grasps: 20}
