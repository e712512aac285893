"""The configuration of one training run: what ``config.yaml`` holds, enough to repeat the run.

Methods (paper, Sec. "Baselines"): ``play`` / ``e2e`` train a fresh policy on the env; ``sar`` trains a fresh
policy through :class:`~sar.wrappers.SynergyActionWrapper`; ``curr`` continues a finished run's policy (its
weights, normaliser and replay buffer) on the env. All share :class:`~sar.agents.AgentConfig`, so the
methods differ only in the wrapper and the starting weights.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from enum import StrEnum
from pathlib import Path
from typing import Any

import yaml

from sar.agents import AgentConfig
from sar.errors import SarError
from sar.synergies import as_enum
from sar.wrappers import check_phi


class Method(StrEnum):
    """How the policy starts and what it acts on."""

    PLAY = "play"
    """A fresh policy on the env (the play phase)."""
    E2E = "e2e"
    """A fresh policy on the target env for the whole budget (RL-E2E)."""
    SAR = "sar"
    """A fresh policy acting through a synergy basis (SAR-RL)."""
    CURR = "curr"
    """The play run's policy, normaliser and replay buffer, trained on (RL+Curr)."""


BOOKKEEPING = ("checkpoint_every", "eval_every", "eval_episodes", "log_every_episodes", "precision_source")
"""TrainConfig fields that change what a run records, not what it learns."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything one run needs; written to ``config.yaml`` so that the file alone repeats the run."""

    env_id: str
    """Gymnasium id of the env trained on."""
    steps: int
    """Samples (env steps summed over envs) of this run."""
    method: Method = Method.PLAY
    seed: int = 0
    """Run seed: every random stream of the run is a child of ``SeedSequence(seed)`` (:mod:`sar.seeding`)."""
    agent: AgentConfig = field(default_factory=AgentConfig)
    synergies: str | None = None
    """Synergy basis (.npz) for method 'sar'; the run keeps a copy (``synergies.npz`` in its directory)
    made at its start, and trains and is scored on that copy only."""
    phi: float = 0.66
    """Weight of SAR in the blend for method 'sar' (hand 0.66, legs 1)."""
    decoding: str | None = None
    """Override the basis' decoding ('inverse' or 'direct') for method 'sar'."""
    init_from: str | None = None
    """Finished run directory whose policy method 'curr' continues."""
    checkpoint_every: int = 10_000
    """Samples between checkpoints (the most a kill -9 can lose)."""
    keep_replay_buffer: bool = True
    """Save the replay buffer in checkpoints (and, for 'curr', start from the play run's)."""
    eval_every: int = 0
    """Samples between evaluations during training (deterministic policy, ``eval_episodes`` episodes, the
    same episode set each time) into ``evals.csv`` and TensorBoard ``eval/``; 0: none."""
    eval_episodes: int = 20
    log_every_episodes: int = 20
    """metrics.csv gets a row (means over the last 100 episodes) after every this many finished episodes."""
    precision_source: str | None = None
    """What decided ``agent.precision`` when it was asked for as 'auto' (written by :func:`sar.train.train`,
    which records the resolved precision in ``agent.precision``); not a setting."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "method", as_enum(Method, self.method, "method"))
        if isinstance(self.agent, dict):
            object.__setattr__(self, "agent", AgentConfig(**self.agent))
        if self.steps < 1 or self.checkpoint_every < 1:
            raise SarError("steps and checkpoint_every must be positive")
        if self.seed < 0:
            raise SarError(f"seed must be a non-negative integer; got {self.seed}")
        if self.eval_every < 0 or self.eval_episodes < 1 or self.log_every_episodes < 1:
            raise SarError(
                "eval_every must be >= 0 (0: no evaluation during training); eval_episodes and "
                "log_every_episodes >= 1"
            )
        check_phi(self.phi)
        if self.method is Method.SAR and not self.synergies:
            raise SarError("method 'sar' needs a synergy basis (synergies: path/to/synergies.npz)")
        if self.method is Method.CURR and not self.init_from:
            raise SarError("method 'curr' needs init_from: the finished play run to continue")

    def same_learning(self, other: TrainConfig) -> bool:
        """Equal but for :data:`BOOKKEEPING` (how often the run logs, checkpoints and evaluates): a run may
        be resumed with those changed, and its config.yaml then records the new values. The precision is
        compared as resolved: 'auto' stands for whatever the other side recorded."""
        keep = {k: getattr(other, k) for k in BOOKKEEPING}
        return self.agent.same_as(other.agent) and replace(self, agent=other.agent, **keep) == other

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["method"] = self.method.value
        data["agent"] = self.agent.to_dict()
        if data["precision_source"] is None:
            del data["precision_source"]
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise SarError(f"unknown config keys {', '.join(unknown)}; valid: {', '.join(sorted(known))}")
        agent = data.get("agent") or {}
        agent_known = {f.name for f in fields(AgentConfig)}
        if set(agent) - agent_known:
            raise SarError(f"unknown agent keys {', '.join(sorted(set(agent) - agent_known))}")
        return cls(**{**data, "agent": AgentConfig(**agent)})

    def save(self, path: Path) -> Path:
        from sar.files import write_text_atomically

        return write_text_atomically(path, yaml.safe_dump(self.to_dict(), sort_keys=False))

    @classmethod
    def load(cls, path: str | Path) -> TrainConfig:
        path = Path(path)
        if not path.is_file():
            raise SarError(f"{path}: no such config file")
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise SarError(f"{path}: not valid YAML ({exc})") from exc
        if not isinstance(data, dict):
            raise SarError(f"{path}: expected a mapping of config keys")
        return cls.from_dict(data)
