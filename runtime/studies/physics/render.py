"""MuJoCo's own renderer for a recorded lap, where an offscreen GL context exists.

MuJoCo renders offscreen through EGL or OSMesa (``MUJOCO_GL``); neither may exist on
a machine without GPU drivers.  :func:`offscreen_gl` tries each in a subprocess (a
missing library can abort the interpreter) and names the first that renders a
frame; :func:`render_lap` replays the recorded ``qpos`` of a lap with a chase camera
and draws the path around the car as small markers, into a GIF.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

_PROBE = """
import mujoco
m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><light pos="0 0 3"/>'
    '<geom type="sphere" size=".1"/></worldbody></mujoco>')
d = mujoco.MjData(m)
mujoco.mj_forward(m, d)
r = mujoco.Renderer(m, 32, 32)
r.update_scene(d)
print(float(r.render().mean()))
"""


def offscreen_gl(timeout: float = 60.0) -> str | None:
    """The first of ``egl``, ``osmesa`` with which MuJoCo renders here, or None."""
    for backend in ("egl", "osmesa"):
        env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
        try:
            proc = subprocess.run([sys.executable, "-c", _PROBE], env=env, timeout=timeout,
                                  capture_output=True, text=True)
        except subprocess.TimeoutExpired:
            continue
        if proc.returncode == 0 and proc.stdout.strip():
            return backend
    return None


_RENDER = """
import json, math, sys
import numpy as np
import mujoco
from PIL import Image
spec = json.load(open(sys.argv[1]))
m = mujoco.MjModel.from_xml_string(open(spec["xml"]).read())
d = mujoco.MjData(m)
qpos = np.load(spec["qpos"])
path_xy = np.load(spec["path_xy"])
r = mujoco.Renderer(m, spec["height"], spec["width"])
cam = mujoco.MjvCamera()
cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
cam.trackbodyid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "chassis")
cam.distance, cam.elevation = spec["distance"], -30.0
frames = []
for k, q in enumerate(qpos):
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    psi = math.atan2(2 * (q[3] * q[6] + q[4] * q[5]), 1 - 2 * (q[5] ** 2 + q[6] ** 2))
    cam.azimuth = math.degrees(psi) + 180.0 + 35.0
    r.update_scene(d, camera=cam)
    scn = r.scene
    near = np.hypot(path_xy[:, 0] - q[0], path_xy[:, 1] - q[1]) < spec["marker_radius"]
    for x, y in path_xy[near][::spec["marker_every"]]:
        if scn.ngeom >= scn.maxgeom:
            break
        mujoco.mjv_initGeom(scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE,
                            np.array([0.05, 0, 0]), np.array([x, y, 0.02]),
                            np.eye(3).ravel(), np.array([0.9, 0.5, 0.1, 1.0], dtype=np.float32))
        scn.ngeom += 1
    frames.append(Image.fromarray(r.render()))
frames[0].save(spec["out"], save_all=True, append_images=frames[1:],
               duration=int(1000 / spec["fps"]), loop=0)
print(len(frames))
"""


def render_lap(xml: str, qpos: np.ndarray, path_xy: np.ndarray, out: Path, backend: str,
               width: int = 400, height: int = 300, fps: int = 20,
               distance: float = 6.0, timeout: float = 900.0) -> Path:
    """A GIF of the lap rendered by MuJoCo with ``backend`` (``offscreen_gl()``'s)."""
    out = Path(out)
    work = out.parent
    files = {"xml": work / "car.xml", "qpos": work / "lap_qpos.npy",
             "path_xy": work / "lap_path.npy"}
    files["xml"].write_text(xml)
    np.save(files["qpos"], qpos)
    np.save(files["path_xy"], path_xy)
    import json

    spec = {k: str(v) for k, v in files.items()}
    spec.update(out=str(out), width=width, height=height, fps=fps, distance=distance,
                marker_radius=12.0, marker_every=10)
    spec_file = work / "lap_render.json"
    spec_file.write_text(json.dumps(spec))
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    proc = subprocess.run([sys.executable, "-c", _RENDER, str(spec_file)], env=env,
                          timeout=timeout, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"MuJoCo's renderer ({backend}) failed: {proc.stderr[-2000:]}")
    for f in (*files.values(), spec_file):
        if f.name != "car.xml":
            f.unlink(missing_ok=True)
    return out

