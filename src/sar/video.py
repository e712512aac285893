"""Pictures of what a policy and a synergy basis do, rendered offscreen by MuJoCo.

- :func:`record_video`: a run's saved policy for a few episodes on an env, as .mp4 (H.264) or .webm (VP9).
- :func:`object_gallery`: the 8 real objects of :mod:`sar.realobjs` in the hand.
- :func:`synergy_poses`: the body held at decode(z) with one synergy coordinate swept over [-1, 1] and the
  others at 0 (paper, Sec. "SAR" and its figure of synergy contributions: what each synergy moves).

Headless rendering needs an OpenGL backend chosen before MuJoCo is imported: :func:`choose_gl` sets
``MUJOCO_GL`` to ``egl`` where a GPU is visible and ``osmesa`` (Debian's libosmesa6) otherwise, unless the
user set it. Frames are encoded by imageio's ffmpeg plugin (the imageio-ffmpeg wheel carries ffmpeg).
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sar.errors import SarError

TARGET_FPS = 30
FORMATS = {".mp4": ("libx264", "yuv420p"), ".webm": ("libvpx-vp9", "yuv420p")}


def choose_gl() -> str:
    """Set ``MUJOCO_GL`` for offscreen rendering (kept if already set); returns it. MuJoCo reads it once, at
    import, so this must run before anything imports ``mujoco`` (``import sar`` does not)."""
    if "mujoco" in sys.modules and "MUJOCO_GL" not in os.environ:
        raise SarError(
            "MuJoCo was imported before sar.video.choose_gl() could pick an offscreen backend; "
            "set MUJOCO_GL=osmesa (CPU) or MUJOCO_GL=egl (GPU) in the environment before starting Python"
        )
    if "MUJOCO_GL" not in os.environ:
        gpu = Path("/dev/nvidia0").exists() or Path("/dev/dri/renderD128").exists()
        os.environ["MUJOCO_GL"] = "egl" if gpu else "osmesa"
    if os.environ["MUJOCO_GL"] == "osmesa":
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    return os.environ["MUJOCO_GL"]


def _check_output(path: Path) -> tuple[str, str]:
    if path.suffix not in FORMATS:
        raise SarError(f"{path}: unknown video format; name it .mp4 or .webm")
    return FORMATS[path.suffix]


class Camera:
    """A free camera that follows the body that matters: the held object (MyoHand, Shadow Hand), the pelvis
    (legs, humanoid)."""

    def __init__(
        self, env: Any, width: int, height: int, follow: Sequence[str] = ("Object", "object", "pelvis")
    ) -> None:
        import mujoco

        choose_gl()
        unwrapped = env.unwrapped
        self.model, self.data = unwrapped.model, unwrapped.data
        # the model's offscreen buffer caps the image (gymnasium's MujocoEnv sets it to its own render size,
        # 480 x 480 for Humanoid-v5); it is a rendering setting only, so grow it to the size asked for
        visual = self.model.vis.global_
        visual.offwidth, visual.offheight = max(visual.offwidth, width), max(visual.offheight, height)
        try:
            self.renderer = mujoco.Renderer(self.model, height, width)
        except Exception as exc:  # the GL backend's own errors (no libOSMesa, no EGL device) vary by type
            raise SarError(
                f"MuJoCo cannot render offscreen with MUJOCO_GL={os.environ.get('MUJOCO_GL')} ({exc}); "
                "install Debian's libosmesa6 (apt-get install libosmesa6) or set MUJOCO_GL=egl on a GPU"
            ) from exc
        names = [self.model.body(i).name for i in range(self.model.nbody)]
        self.body = next((names.index(n) for n in (*follow, "pelvis", "root") if n in names), 0)
        self.camera = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(self.model, self.camera)
        legs = names[self.body] in ("pelvis", "root")
        self.camera.distance = 3.0 if legs else 0.45
        self.camera.azimuth, self.camera.elevation = (90.0, -15.0) if legs else (135.0, -25.0)
        # gymnasium-robotics places its goal marker (the target object beside the hand) in a callback that
        # only its own render() calls; its default camera looks from the other side
        self._place_goal = getattr(unwrapped, "_render_callback", None)
        if self._place_goal is not None and names[self.body] == "object":
            self.camera.distance, self.camera.azimuth = 0.5, 55.0

    def frame(self, offset: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
        """The scene seen from the camera, looking at the followed body (plus ``offset``, metres)."""
        if self._place_goal is not None:
            self._place_goal()
        self.camera.lookat[:] = self.data.xpos[self.body] + np.asarray(offset)
        self.renderer.update_scene(self.data, camera=self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def _stride(env: Any) -> tuple[int, float]:
    """Render every ``stride``-th env step so the clip plays at about 30 fps in real time. The control
    step is the env's ``dt`` (gymnasium's MujocoEnv, gymnasium-robotics: timestep x ``n_substeps``), else
    MuJoCo's timestep x ``frame_skip`` (MyoSuite)."""
    unwrapped = env.unwrapped
    dt = getattr(unwrapped, "dt", None)
    if not isinstance(dt, float | int) or dt <= 0:
        dt = float(unwrapped.model.opt.timestep) * int(getattr(unwrapped, "frame_skip", 1))
    stride = max(1, round(1 / (dt * TARGET_FPS)))
    return stride, 1 / (dt * stride)


def _write(path: Path, frames: Sequence[np.ndarray], fps: float) -> Path:
    import imageio.v3 as iio

    codec, pixels = _check_output(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, np.stack(frames), plugin="FFMPEG", fps=fps, codec=codec, pixelformat=pixels)
    return path


def record_video(
    run: Any,
    out: str | Path,
    env_id: str | None = None,
    *,
    episodes: int = 3,
    seed: int = 0,
    which: str = "final",
    width: int = 512,
    height: int = 384,
    progress: bool = False,
) -> dict[str, Any]:
    """Render ``episodes`` of the run's deterministic policy on ``env_id`` (default: its own env) into
    ``out``; returns what was recorded (the env id, frames, fps, per-episode return and success)."""
    from tqdm.auto import tqdm

    from sar.rollout import run_episode
    from sar.runs import Run

    out = Path(out)
    _check_output(out)
    if episodes < 1:
        raise SarError("--episodes must be at least 1")
    if str(run).endswith(".safetensors"):  # a policy exported by `sar export`
        from sar.export import load_policy

        run = load_policy(run)
        policy, env, own_env = run, run.make_env(env_id), run.env_id
    else:
        run = run if isinstance(run, Run) else Run.open(run)
        policy, env, own_env = run.policy(which), run.make_env(env_id), run.config.env_id
    camera = Camera(env, width, height)
    stride, fps = _stride(env)
    frames: list[np.ndarray] = []
    record: list[dict[str, Any]] = []
    steps = {"n": 0}

    def on_step(_action: np.ndarray, _info: dict) -> bool:
        steps["n"] += 1
        if steps["n"] % stride == 0:
            frames.append(camera.frame())
        return True

    try:
        for k in tqdm(range(episodes), desc="episodes", disable=not progress):
            steps["n"] = 0
            first = lambda: frames.append(camera.frame())  # noqa: E731
            episode = run_episode(env, policy, seed=seed + k, on_step=on_step, on_reset=first)
            solved = bool(episode.last_info.get("solved", False))
            record.append(
                {"return": episode.episode_return, "length": episode.length, "solved_final": solved}
            )
            frames.extend([frames[-1]] * math.ceil(fps / 2))  # half a second of the final state
    finally:
        camera.close()
        env.close()
    _write(out, frames, fps)
    recorded = env_id or own_env
    return {"path": str(out), "env_id": recorded, "frames": len(frames), "fps": fps, "episodes": record}


def synergy_poses(
    basis_path: str | Path,
    env_id: str,
    out: str | Path,
    *,
    synergies: int = 5,
    values: Sequence[float] = (-1.0, -0.5, 0.0, 0.5, 1.0),
    hold_steps: int = 30,
    seed: int = 0,
    width: int = 320,
    height: int = 240,
) -> Path:
    """One image: row k shows the body after holding synergy k at each of ``values`` (the others at 0,
    phi = 1: the env gets decode(z) only) for ``hold_steps`` env steps from the same reset state."""
    from sar.envs import make_env
    from sar.synergies import SynergyBasis
    from sar.wrappers import SynergyActionWrapper

    basis = SynergyBasis.load(basis_path)
    if not 1 <= synergies <= basis.n_synergies:
        raise SarError(f"--synergies must lie in 1..{basis.n_synergies} (the basis' N); got {synergies}")
    env = SynergyActionWrapper(make_env(env_id), basis, 1.0)
    camera = Camera(env, width, height, follow=("lunate_r", "pelvis"))  # the wrist: the object may fall
    rows = []
    try:
        for k in range(synergies):
            row = []
            for value in values:
                env.reset(seed=seed)
                action = np.zeros(env.action_space.shape, dtype=np.float32)
                action[k] = value
                for _ in range(hold_steps):
                    env.step(action)
                row.append(camera.frame())
            rows.append(np.concatenate(row, axis=1))
    finally:
        camera.close()
        env.close()
    return _contact_sheet(np.concatenate(rows, axis=0), values, synergies, width, height, Path(out))


def _contact_sheet(
    image: np.ndarray, values: Sequence[float], synergies: int, width: int, height: int, out: Path
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(image.shape[1] / 100 + 0.8, image.shape[0] / 100 + 0.8), dpi=100)
    ax.imshow(image)
    ax.set_xticks([width * (i + 0.5) for i in range(len(values))], [f"z = {v:+.1f}" for v in values])
    ax.set_yticks(
        [height * (k + 0.5) for k in range(synergies)], [f"synergy {k + 1}" for k in range(synergies)]
    )
    ax.set_title("Body held at decode(z): one synergy swept, the others 0 (phi = 1)", fontsize=10)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


def object_gallery(
    out: str | Path, *, settle_steps: int = 4, seed: int = 0, width: int = 320, height: int = 280
) -> Path:
    """One image of the RealWorldObjs set: each object on the MyoHand's palm after ``settle_steps`` env
    steps with relaxed muscles, its target orientation drawn as the translucent copy above."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sar.envs import make_env
    from sar.realobjs import REAL_OBJECTS

    tiles = []
    for obj in REAL_OBJECTS:
        env = make_env(obj.env_id)
        camera = Camera(env, width, height)
        try:
            env.reset(seed=seed)
            relaxed = np.full(env.action_space.shape, -1.0, dtype=np.float32)
            for _ in range(settle_steps):
                env.step(relaxed)
            camera.camera.distance = 0.5
            tiles.append(camera.frame(offset=(0.0, 0.0, 0.08)))  # the object and its target above
        finally:
            camera.close()
            env.close()
    columns = 4
    rows = math.ceil(len(tiles) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(columns * width / 100, rows * (height / 100 + 0.5)))
    for ax, tile, obj in zip(np.ravel(axes), tiles, REAL_OBJECTS, strict=False):
        ax.imshow(tile)
        ax.set_title(f"{obj.name} ({obj.extent * 100:.1f} cm)", fontsize=9)
        ax.axis("off")
    for ax in np.ravel(axes)[len(tiles) :]:
        ax.axis("off")
    fig.suptitle("RealWorldObjs substitute set (pybullet_data meshes) in the MyoHand; target pose above")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
