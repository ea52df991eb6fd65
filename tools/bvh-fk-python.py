"""Joint world positions of a BVH file as a Python reader sees it (for tests/bvh_readers.rs).

Usage: python3 bvh-fk-python.py {bvhio|blender} FILE.bvh [STEP]

Prints the same JSON as bvh-fk-three.mjs: {"joints": [...], "frames": [...], "positions": [...]}, in
the file's units and axes (Y up), for every STEP-th frame, end sites left out.
- bvhio (pip install bvhio): readAsHierarchy, loadPose, PositionWorld.
- blender (pip install bpy==4.5.4, Python 3.11): bpy.ops.import_anim.bvh exactly as the application's
  File > Import > Motion Capture (.bvh) runs it, scale 1, the file's Y up turned to Blender's Z up; the
  pose bones' heads are read back per frame and turned back to Y up.
"""

import contextlib
import json
import sys


def read_bvhio(path, step):
    import bvhio

    root = bvhio.readAsHierarchy(path)
    layout = [j for j, _, _ in root.layout()]
    frame_count = len(root.Keyframes)
    frames, positions = [], []
    for f in range(0, frame_count, step):
        root.loadPose(f)
        frames.append(f)
        positions.append([[j.PositionWorld.x, j.PositionWorld.y, j.PositionWorld.z] for j in layout])
    return [j.Name for j in layout], frames, positions


def read_blender(path, step):
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(
        filepath=path,
        global_scale=1.0,
        frame_start=1,
        use_fps_scale=False,
        rotate_mode="NATIVE",
        axis_forward="-Z",
        axis_up="Y",
    )
    obj = bpy.context.selected_objects[0]
    bones = list(obj.pose.bones)
    action = obj.animation_data.action
    first, last = (int(round(v)) for v in action.frame_range)
    frames, positions = [], []
    for f in range(0, last - first + 1, step):
        bpy.context.scene.frame_set(first + f)
        frames.append(f)
        row = []
        for b in bones:
            p = obj.matrix_world @ b.head
            # Blender is Z up: (x, y, z) here is (x, -z, y) in the file.
            row.append([p.x, p.z, -p.y])
        positions.append(row)
    return [b.name for b in bones], frames, positions


def main():
    if len(sys.argv) < 3 or sys.argv[1] not in ("bvhio", "blender"):
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    step = max(1, int(sys.argv[3])) if len(sys.argv) > 3 else 1
    reader = read_bvhio if sys.argv[1] == "bvhio" else read_blender
    # Readers print progress: keep standard output for the JSON alone.
    with contextlib.redirect_stdout(sys.stderr):
        joints, frames, positions = reader(sys.argv[2], step)
    sys.stdout.write(json.dumps({"joints": joints, "frames": frames, "positions": positions}))


if __name__ == "__main__":
    main()
