"""The RL agent behind one small interface: SAC (or a successor) with the paper's settings, on SB3.

Paper, appendix "SAC hyperparameters": MlpPolicy with actor and critic [400, 300], learning rate linearly
scheduled from 1e-3, learning starts 3000, batch 256, tau 0.02, gamma 0.98. Observations are normalised
with a running mean / std and clipped to +-10, as the MyoSuite tutorial does with VecNormalize; the
statistics are saved beside the model (as plain arrays) so evaluation uses the ones the policy saw.

The number of envs and the updates per env step are settings because they matter most on MyoSuite (users
of the reference code, REFERENCE.md). Backend: stable-baselines3 (torch), the reference's library; sbx is
not the default until its per-sample learning has been compared with SB3's on myoHandReorient8-v0.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from enum import StrEnum
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sar.errors import SarError
from sar.learners import (
    DEFAULTS,
    LEARNER_FIELDS,
    Algo,
    LrSchedule,
    algo_class,
    optimizer_settings,
    policy_class,
)
from sar.origin import check_before_unpickling
from sar.policies import Policy
from sar.synergies import as_enum


class Precision(StrEnum):
    """Precision of the networks' matrix products (:mod:`sar.precision`)."""

    FP32 = "fp32"
    BF16 = "bf16"
    AUTO = "auto"
    """bf16 where the hardware multiplies bfloat16 natively (a CUDA GPU with bf16, a CPU with AMX or
    AVX512-BF16), fp32 elsewhere: :func:`resolve_precision`."""


def resolve_precision(precision: Precision | str, device: str = "cpu") -> Precision:
    """The precision ``auto`` stands for on this machine (others unchanged). On CPUs without bfloat16
    units torch emulates the products and bf16 would be slower, so ``auto`` falls back to fp32 there."""
    return decide_precision(precision, device)[0]


def decide_precision(precision: Precision | str, device: str = "cpu") -> tuple[Precision, str]:
    """The precision to run and what decided it (e.g. ``'auto: cpu has amx_bf16'``), for the run's
    records: runs of one sweep on different machines, or one run resumed elsewhere, must not silently
    train in two precisions."""
    precision = as_enum(Precision, precision, "precision")
    if precision is not Precision.AUTO:
        return precision, "asked for"
    if device.startswith("cuda"):
        import torch

        native = torch.cuda.is_bf16_supported()
        name = torch.cuda.get_device_name()
        chosen = Precision.BF16 if native else Precision.FP32
        return chosen, f"auto: {name} {'has' if native else 'lacks'} bf16"
    flags = _cpu_bf16_flags()
    if flags:
        return Precision.BF16, f"auto: cpu has {'+'.join(flags)}"
    return Precision.FP32, "auto: cpu has neither amx_bf16 nor avx512_bf16"


def check_precision_runs_here(precision: Precision | str, device: str = "cpu") -> str | None:
    """For a recorded precision about to be used again: raise if this machine cannot run it, or return a
    one-line note when it runs but slowly (bf16 emulated on a CPU without bfloat16 units); None if fine."""
    precision = as_enum(Precision, precision, "precision")
    if precision is not Precision.BF16:
        return None
    if device.startswith("cuda"):
        import torch

        if not torch.cuda.is_bf16_supported():
            raise SarError(
                f"this run was recorded in bf16, which {torch.cuda.get_device_name()} does not support; "
                "resume it on a machine with bf16 (or start a new run with --precision fp32)"
            )
        return None
    if not _cpu_bf16_flags():
        return (
            "this run was recorded in bf16 and continues in bf16, emulated on this CPU (no amx_bf16 or "
            "avx512_bf16): slower, same arithmetic"
        )
    return None


def resolve_device(device: str) -> str:
    """The torch device ``device`` stands for here ('auto': 'cuda' when torch sees a GPU, else 'cpu')."""
    if device != "auto":
        return device
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


def _cpu_bf16_flags() -> list[str]:
    from sar.provenance import cpu_info

    flags = cpu_info()[1]
    return [flag for flag in ("amx_bf16", "avx512_bf16") if flag in flags]


@dataclass(frozen=True)
class AgentConfig:
    """Hyperparameters of the agent; defaults are the paper's (appendix) unless noted."""

    algo: Algo = Algo.SAC
    """Learner (:mod:`sar.learners`): sac (the paper's), tqc, crossq or simba. The fields below marked
    "learner's default" are filled in from ``sar.learners.DEFAULTS[algo]`` where left unset (None), and
    config.yaml records the values filled in."""
    net_arch: tuple[int, ...] | None = None
    """Hidden layers of the actor (learner's default; sac: the paper's [400, 300] for actor and critic;
    simba: one width per residual block)."""
    critic_arch: tuple[int, ...] | None = None
    """Hidden layers of the critics (learner's default; sac: the same as net_arch)."""
    learning_rate: float | None = None
    """Initial learning rate (learner's default; sac: the paper's 1e-3)."""
    lr_schedule: LrSchedule | None = None
    """'linear' (to 0 over the run: the paper's SAC) or 'constant' (learner's default)."""
    learning_starts: int = 3000
    """Env steps of uniform random actions before the first update."""
    batch_size: int | None = None
    """Learner's default (all: 256)."""
    tau: float | None = None
    """Target network update rate (learner's default; sac: 0.02; crossq has no target network: None)."""
    weight_decay: float | None = None
    """AdamW's decoupled weight decay (learner's default; simba 1e-2, others 0: Adam)."""
    policy_delay: int | None = None
    """Critic updates per actor update (learner's default; crossq 3, others 1)."""
    ent_coef_init: float | None = None
    """Initial entropy temperature, tuned automatically from there (learner's default; simba 0.01, others
    SB3's 1.0)."""
    target_entropy_scale: float | None = None
    """Target entropy = -scale x action dimensions (learner's default; simba 0.5, others 1)."""
    n_critics: int | None = None
    """Q networks; with 2 or more, targets and the actor's loss take their minimum (clipped double Q).
    Learner's default: simba 1 (SimBa's MyoSuite setting), others 2."""
    gamma: float = 0.98
    buffer_size: int = 300_000
    """Replay capacity (the MyoSuite tutorial's 3e5; the paper does not say)."""
    n_envs: int = 1
    """Parallel envs feeding the buffer (each env step of all envs counts n_envs samples)."""
    updates_per_step: float = 1.0
    """Gradient updates per sample collected (1 = the paper's and the tutorial's setting)."""
    normalize_obs: bool = True
    clip_obs: float = 10.0
    precision: Precision = Precision.FP32
    """Precision of the networks' matrix products: fp32, or bf16 (float32 everywhere else; see
    :mod:`sar.precision`)."""
    device: str = "auto"
    """torch device of the networks: 'auto' (a GPU when torch sees one, else the CPU), 'cpu', 'cuda', ..."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "algo", as_enum(Algo, self.algo, "algo"))
        object.__setattr__(self, "precision", as_enum(Precision, self.precision, "precision"))
        self._fill_learner_defaults()
        if self.n_envs < 1:
            raise SarError(f"n_envs must be >= 1; got {self.n_envs}")
        if not self.updates_per_step > 0:
            raise SarError(f"updates_per_step must be > 0; got {self.updates_per_step}")
        if self.learning_rate <= 0 or self.batch_size < 1 or self.buffer_size < self.batch_size:
            raise SarError("learning_rate must be > 0 and buffer_size >= batch_size >= 1")
        train_freq, gradient_steps = self.schedule()
        actual = gradient_steps / (train_freq * self.n_envs)
        if abs(actual - self.updates_per_step) > 1e-9:
            raise SarError(
                f"updates_per_step={self.updates_per_step} with n_envs={self.n_envs} cannot be scheduled "
                f"exactly (nearest: {actual:g}); updates_per_step x n_envs must be an integer or 1/integer"
            )

    def _fill_learner_defaults(self) -> None:
        defaults = DEFAULTS[self.algo]
        if self.algo is Algo.CROSSQ and self.tau is not None:
            raise SarError("crossq has no target network, so no tau: leave agent.tau unset")
        for name in LEARNER_FIELDS:
            if getattr(self, name) is None:
                object.__setattr__(self, name, getattr(defaults, name))
        if self.critic_arch is None:
            object.__setattr__(self, "critic_arch", self.net_arch)
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        object.__setattr__(self, "critic_arch", tuple(int(n) for n in self.critic_arch))
        object.__setattr__(self, "lr_schedule", as_enum(LrSchedule, self.lr_schedule, "lr_schedule"))
        if self.algo is Algo.SIMBA:
            from sar.simba import block_width

            block_width(self.net_arch), block_width(self.critic_arch)
        if self.policy_delay < 1 or self.weight_decay < 0 or self.ent_coef_init <= 0 or self.n_critics < 1:
            raise SarError("policy_delay and n_critics must be >= 1, weight_decay >= 0 and ent_coef_init > 0")

    def with_learner(self, algo: Algo | str) -> AgentConfig:
        """This config with another learner: the run settings (envs, updates per sample, replay, gamma,
        precision, ...) kept, the learner's own settings (``sar.learners.LEARNER_FIELDS``) at its defaults."""
        return replace(self, algo=algo, **dict.fromkeys(LEARNER_FIELDS))

    def same_as(self, other: AgentConfig) -> bool:
        """Equal, with the precision compared as resolved: 'auto' stands for whatever the other side
        recorded (a run's config.yaml records the precision 'auto' resolved to)."""
        if "auto" in (self.precision.value, other.precision.value):
            return replace(self, precision=other.precision) == other
        return self == other

    def learner_label(self) -> str:
        """The learner's name, with its actor / critic widths where they are not the learner's defaults:
        ``sac``, ``sac [200, 150]``, ``crossq [64, 64] / [256, 256]`` (plans, the presets table)."""
        defaults = DEFAULTS[self.algo]
        critic = defaults.critic_arch or defaults.net_arch
        critics = "" if self.n_critics == defaults.n_critics else f", {self.n_critics} critics"
        if (self.net_arch, self.critic_arch) == (defaults.net_arch, critic):
            return self.algo.value + critics
        if self.net_arch == self.critic_arch:
            return f"{self.algo.value} {list(self.net_arch)}{critics}"
        return f"{self.algo.value} {list(self.net_arch)} / {list(self.critic_arch)}{critics}"

    def schedule(self) -> tuple[int, int]:
        """(train_freq in vector steps, gradient_steps) giving ``updates_per_step`` per sample."""
        per_call = self.updates_per_step * self.n_envs
        if per_call >= 1:
            return 1, round(per_call)
        return round(1.0 / per_call), 1

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["algo"] = self.algo.value
        data["precision"] = self.precision.value
        data["net_arch"] = list(self.net_arch)
        data["critic_arch"] = list(self.critic_arch)
        data["lr_schedule"] = self.lr_schedule.value
        return data


def linear_schedule(initial: float) -> Callable[[float], float]:
    """SB3 schedule: ``progress_remaining`` goes 1 -> 0 over the run, so the rate goes initial -> 0."""

    def rate(progress_remaining: float) -> float:
        return progress_remaining * initial

    return rate


def learner_settings(config: AgentConfig) -> dict[str, Any]:
    """The constructor arguments of the learner that ``config`` sets (all but the policy and its networks);
    also what RL+Curr overrides in a loaded model (:meth:`Agent.continue_from`)."""
    train_freq, gradient_steps = config.schedule()
    rate = config.learning_rate
    settings: dict[str, Any] = {
        "learning_rate": linear_schedule(rate) if config.lr_schedule is LrSchedule.LINEAR else rate,
        "buffer_size": config.buffer_size,
        "learning_starts": config.learning_starts,
        "batch_size": config.batch_size,
        "gamma": config.gamma,
        "train_freq": train_freq,
        "gradient_steps": gradient_steps,
        "ent_coef": f"auto_{config.ent_coef_init:g}",
    }
    if config.tau is not None:
        settings["tau"] = config.tau
    if config.algo is Algo.CROSSQ:
        settings["policy_delay"] = config.policy_delay
    return settings


def _entropy_target(config: AgentConfig, venv: Any) -> dict[str, Any]:
    """SB3's 'auto' target entropy is -|A|; other scales (SimBa's -|A|/2) need the action dimension."""
    if config.target_entropy_scale == 1.0:
        return {}
    return {"target_entropy": -config.target_entropy_scale * float(np.prod(venv.action_space.shape))}


def policy_kwargs(config: AgentConfig) -> dict[str, Any]:
    """The policy's networks and optimiser."""
    kwargs = {
        "net_arch": {"pi": list(config.net_arch), "qf": list(config.critic_arch)},
        **optimizer_settings(config.algo, config.weight_decay),
    }
    if config.n_critics != 2:  # SB3's default: left out, so the saved models of the presets stay as they were
        kwargs["n_critics"] = config.n_critics
    return kwargs


def silent_logger() -> Any:
    """An SB3 logger that writes nothing. SB3's default (``configure(None, ...)``, which ``learn`` makes
    when no logger was set) creates an empty ``SB3-<date>`` folder in the temporary directory each time."""
    from stable_baselines3.common.logger import Logger

    return Logger(folder=None, output_formats=[])


def _prepare(model: Any, config: AgentConfig) -> None:
    """What a built or loaded model gets before it trains: bf16 products where asked for
    (:mod:`sar.precision`), no critic weight gradients in the actor's loss (:mod:`sar.frozen_critic`:
    the same numbers, fewer products), and a logger that writes nothing (``sar train`` gives it TensorBoard:
    :func:`sar.callbacks.log_losses_to_tensorboard`; :func:`silent_logger`). None is saved with the model,
    so all are applied on every load."""
    from sar.frozen_critic import freeze_critic_in_actor_loss  # imports torch

    model.set_logger(silent_logger())

    if resolve_precision(config.precision, str(model.device)) is Precision.BF16:
        from sar.precision import use_bf16_matmuls

        use_bf16_matmuls(model.policy)
    freeze_critic_in_actor_loss(model)


def make_vec_env(env_fns: Sequence[Callable[[], gym.Env]], config: AgentConfig) -> Any:
    """One DummyVecEnv of the factories (one process: on 2 cores subprocess envs gain nothing), with
    VecNormalize on observations only (clip 10) as in the reference."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    if len(env_fns) != config.n_envs:
        raise ValueError(f"{len(env_fns)} env factories for n_envs={config.n_envs}")
    venv = DummyVecEnv(list(env_fns))
    return VecNormalize(
        venv, norm_obs=config.normalize_obs, norm_reward=False, clip_obs=config.clip_obs, gamma=config.gamma
    )


class Agent:
    """A model and its observation normaliser, created, trained, saved and loaded together."""

    def __init__(self, model: Any, config: AgentConfig, normalizer: Any) -> None:
        self.model = model
        self.config = config
        self.normalizer = normalizer
        """VecNormalize while training; a :class:`FrozenNormalizer` for a policy loaded on its own."""

    @classmethod
    def create(cls, config: AgentConfig, venv: Any, seed: int, total_steps: int | None = None) -> Agent:
        """A fresh model on ``venv`` (from :func:`make_vec_env`)."""
        model = algo_class(config.algo)(
            policy_class(config.algo),
            venv,
            **learner_settings(config),
            **_entropy_target(config, venv),
            policy_kwargs=policy_kwargs(config),
            seed=seed,
            device=config.device,
            verbose=0,
        )
        _prepare(model, config)
        return cls(model, config, venv)

    @classmethod
    def continue_from(cls, directory: str | Path, config: AgentConfig, venv: Any, seed: int) -> Agent:
        """A saved agent's weights, optimisers and normaliser, trained on under ``config`` and ``seed``
        (RL+Curr): every learner setting (:func:`learner_settings`) is the new run's, not the saved
        model's, and the step counter starts at 0. The replay buffer is not loaded here."""
        directory = Path(directory)
        if not (directory / "model.zip").is_file():
            raise SarError(f"{directory}: no model.zip; not a saved agent")
        settings = {**learner_settings(config), "learning_starts": 0}  # the policy acts from the start
        check_before_unpickling(directory)
        model = algo_class(config.algo).load(
            directory / "model.zip", env=venv, device=config.device, seed=seed, **settings
        )
        model.num_timesteps = 0
        model.set_random_seed(seed)
        _check_critics(model, config, directory)
        _prepare(model, config)
        load_normalizer(venv, directory / "obs_norm.npz")
        return cls(model, config, venv)

    def policy(self, deterministic: bool = True) -> Policy:
        """``obs -> action`` for one raw observation, normalised with the frozen training statistics."""
        venv = self.normalizer

        def act(obs: np.ndarray) -> np.ndarray:
            normed = venv.normalize_obs(np.asarray(obs, dtype=np.float64)[None])
            action, _ = self.model.predict(normed, deterministic=deterministic)
            return np.asarray(action)[0]

        act.description = f"{self.config.algo.value} ({'deterministic' if deterministic else 'stochastic'})"  # type: ignore[attr-defined]
        return act

    # ------------------------------------------------------------------ files
    def save(self, directory: str | Path, *, replay_buffer: bool = True) -> Path:
        """Write ``model.zip``, ``obs_norm.npz`` and (optionally) ``replay_buffer.npz`` into ``directory``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        self.model.save(directory / "model.zip")
        save_normalizer(self.normalizer, directory / "obs_norm.npz")
        if replay_buffer:
            from sar.checkpoints import BUFFER, save_buffer

            save_buffer(self.model.replay_buffer, directory / BUFFER)
        return directory

    @classmethod
    def load(
        cls,
        directory: str | Path,
        config: AgentConfig,
        venv: Any | None = None,
        *,
        replay_buffer: bool = True,
    ) -> Agent:
        """Load what :meth:`save` wrote; with ``venv`` the model is attached to it (to keep training) and the
        normaliser statistics are restored into it."""
        directory = Path(directory)
        if not (directory / "model.zip").is_file():
            raise SarError(f"{directory}: no model.zip; not a saved agent")
        check_before_unpickling(directory)
        model = algo_class(config.algo).load(directory / "model.zip", env=venv, device=config.device)
        _check_critics(model, config, directory)
        _prepare(model, config)
        if venv is None:
            return cls(model, config, FrozenNormalizer.load(directory / "obs_norm.npz"))
        load_normalizer(venv, directory / "obs_norm.npz")
        if replay_buffer:
            from sar.checkpoints import load_saved_buffer

            load_saved_buffer(model, directory)
        return cls(model, config, venv)


def _check_critics(model: Any, config: AgentConfig, directory: Path) -> None:
    """SB3 rebuilds a saved model's networks from what it saved, so a config that asks for another number of
    critics would go on with the saved one unseen (a simba run saved before simba's default became one
    critic, 2026-12-23, has two)."""
    saved = model.policy.critic_kwargs.get("n_critics", 2)
    if saved != config.n_critics:
        raise SarError(
            f"{directory}: the saved model has {saved} critics but the config asks for {config.n_critics}; "
            f"set agent.n_critics: {saved} in the run's config.yaml to go on with the saved model"
        )


def save_normalizer(normalizer: Any, path: Path) -> None:
    """The observation statistics (of a VecNormalize or a FrozenNormalizer) as plain arrays."""
    rms = getattr(normalizer, "obs_rms", normalizer)
    np.savez(
        path,
        mean=rms.mean,
        var=rms.var,
        count=np.array(rms.count),
        clip_obs=np.array(normalizer.clip_obs),
        epsilon=np.array(normalizer.epsilon),
    )


def load_normalizer(venv: Any, path: Path) -> None:
    with np.load(path, allow_pickle=False) as data:
        venv.obs_rms.mean = data["mean"].copy()
        venv.obs_rms.var = data["var"].copy()
        venv.obs_rms.count = float(data["count"])


@dataclass(frozen=True)
class FrozenNormalizer:
    """Saved observation statistics, applied without updating (evaluation of a loaded policy)."""

    mean: np.ndarray
    var: np.ndarray
    count: float
    clip_obs: float
    epsilon: float

    @classmethod
    def load(cls, path: Path) -> FrozenNormalizer:
        if not path.is_file():
            raise SarError(f"{path}: missing; the policy's observation statistics were not saved")
        with np.load(path, allow_pickle=False) as data:
            return cls(
                data["mean"],
                data["var"],
                float(data["count"]),
                float(data["clip_obs"]),
                float(data["epsilon"]),
            )

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        return np.clip((obs - self.mean) / np.sqrt(self.var + self.epsilon), -self.clip_obs, self.clip_obs)
