"""The simulated robot and building (numpy + MuJoCo, never torch).

MuJoCo picks its OpenGL backend when it is first imported, so headless EGL rendering is
selected here, before any submodule imports mujoco. A user's own MUJOCO_GL wins.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
