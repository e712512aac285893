"""Trained policies as one pickle-free file: ``sar export`` writes it, :func:`load_policy` reads it.

A run directory cannot be shared safely: SB3's ``model.zip`` deserialises pickled objects (its schedules,
spaces, policy class), so loading a downloaded run can execute whatever it contains. The exported file is a
safetensors file (the format the Hugging Face ecosystem moved weights to for this reason): the deterministic
actor's weights as plain float32 tensors, the observation normaliser, the action bounds, the synergy basis
and phi of a SAR-RL run, and a JSON description (the env id, the layers in order, the learner) in its
metadata. :func:`load_policy` runs the actor in numpy, so it needs neither torch nor SB3.

The actor is evaluated as SB3 does in ``predict(deterministic=True)``: normalise and clip the observation,
the hidden layers (Linear, ReLU, LayerNorm, SimBa's residual blocks, CrossQ's batch renormalisation with its
running statistics), the mean head, tanh, then rescale from [-1, 1] to the action space. In float32:
a run trained with bf16 matrix products gives actions within bf16's rounding of these.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sar.errors import SarError

FORMAT = "sar-policy"
FORMAT_VERSION = 1
_BASIS_ARRAYS = (
    "pca_mean", "pca_components", "ica_mean", "ica_mixing", "ica_unmixing", "source_min", "source_max", "vaf",
)  # fmt: skip


# ------------------------------------------------------------------------------------------------- export
def _layers(module: Any, prefix: str, tensors: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """A flat description of ``module``'s forward pass, its parameters added to ``tensors``."""
    from torch import nn

    from sar.simba import ResidualBlock

    def keep(name: str, value: Any) -> str:
        key = f"{prefix}.{name}"
        tensors[key] = value.detach().cpu().float().numpy().copy()
        return key

    kind = type(module).__name__
    if isinstance(module, nn.Sequential):
        out = []
        for i, child in enumerate(module):
            out += _layers(child, f"{prefix}.{i}", tensors)
        return out
    if isinstance(module, nn.Linear):
        spec = {"type": "linear", "weight": keep("weight", module.weight)}
        if module.bias is not None:
            spec["bias"] = keep("bias", module.bias)
        return [spec]
    if isinstance(module, nn.ReLU | nn.Tanh | nn.ELU | nn.LeakyReLU):
        return [{"type": kind.lower()}]
    if isinstance(module, nn.Flatten | nn.Identity):
        return []
    if isinstance(module, nn.LayerNorm):
        weight, bias = keep("weight", module.weight), keep("bias", module.bias)
        return [{"type": "layernorm", "weight": weight, "bias": bias, "eps": float(module.eps)}]
    if isinstance(module, ResidualBlock):
        return [{"type": "residual", "body": _layers(module.norm, f"{prefix}.norm", tensors)
                 + _layers(module.mlp, f"{prefix}.mlp", tensors)}]  # fmt: skip
    if kind.startswith("BatchRenorm"):
        mean, var = keep("ra_mean", module.ra_mean), keep("ra_var", module.ra_var)
        scale, bias = keep("scale", module.scale), keep("bias", module.bias)
        return [{"type": "batchrenorm", "mean": mean, "var": var, "scale": scale, "bias": bias,
                 "eps": float(module.eps)}]  # fmt: skip
    raise SarError(f"cannot export a {kind} layer (sar exports Linear, activations, LayerNorm, SimBa blocks, "
                   "BatchRenorm)")  # fmt: skip


def export_run(run_dir: str | Path, output: str | Path, which: str = "final") -> Path:
    """Write the policy of a run (``final`` or ``checkpoint``) to ``output``: .safetensors, or .onnx for use
    outside Python (:mod:`sar.onnx_export`). ``run_dir`` may also be a .safetensors file, to convert."""
    output = Path(output)
    if output.suffix not in (".safetensors", ".onnx"):
        raise SarError(f"{output}: give a .safetensors (or .onnx) file name for the exported policy")
    if Path(run_dir).suffix == ".safetensors":
        if output.suffix != ".onnx":
            raise SarError(f"{run_dir} is a policy file already; convert it with -o {output.stem}.onnx")
        policy = load_policy(run_dir)
    else:
        tensors, meta = _collect(run_dir, which)
        policy = ExportedPolicy(output, meta, tensors)
    if output.suffix == ".onnx":
        from sar.onnx_export import write_onnx

        return write_onnx(policy, output)
    from safetensors.numpy import save

    from sar.files import write_bytes_atomically

    output.parent.mkdir(parents=True, exist_ok=True)
    return write_bytes_atomically(output, save(policy.tensors, metadata={"sar": json.dumps(policy.meta)}))


def _collect(run_dir: str | Path, which: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The tensors and the JSON description of a run's deterministic policy."""
    from sar.runs import Run

    run = Run.open(run_dir)
    agent = run.agent(which)
    actor = agent.model.policy.actor
    if getattr(actor, "use_sde", False):
        raise SarError("exporting gSDE actors is not supported")
    tensors: dict[str, np.ndarray] = {}
    layers = _layers(actor.latent_pi, "actor.latent_pi", tensors) + _layers(actor.mu, "actor.mu", tensors)
    norm = agent.normalizer
    rms = getattr(norm, "obs_rms", norm)
    tensors["obs.mean"] = np.asarray(rms.mean, dtype=np.float64)
    tensors["obs.var"] = np.asarray(rms.var, dtype=np.float64)
    space = agent.model.action_space
    tensors["action.low"], tensors["action.high"] = (
        space.low.astype(np.float64),
        space.high.astype(np.float64),
    )
    meta: dict[str, Any] = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "env_id": run.config.env_id,
        "method": run.config.method.value, "algo": run.config.agent.algo.value, "which": which,
        "step": run.fingerprint(which)["step"], "layers": layers, "squash": "tanh",
        "normalize_obs": bool(run.config.agent.normalize_obs),
        "clip_obs": float(norm.clip_obs), "epsilon": float(norm.epsilon), "basis": None,
    }  # fmt: skip
    from sar.runconfig import Method

    basis = run.basis() if run.config.method is Method.SAR else None
    if basis is not None:
        for name in _BASIS_ARRAYS:
            tensors[f"basis.{name}"] = np.asarray(getattr(basis, name), dtype=np.float64)
        meta["basis"] = {
            "space": basis.space.value, "decoding": run.config.decoding or basis.decoding.value,
            "phi": run.config.phi, "task_specific": run.config.phi < 1.0, "info": basis.info,
        }  # fmt: skip
    return tensors, json.loads(json.dumps(meta, default=str))  # as load_policy will read it back


# --------------------------------------------------------------------------------------------------- load
def _forward(layers: list[dict[str, Any]], x: np.ndarray, t: dict[str, np.ndarray]) -> np.ndarray:
    for layer in layers:
        kind = layer["type"]
        if kind == "linear":
            x = x @ t[layer["weight"]].T + (t[layer["bias"]] if "bias" in layer else 0.0)
        elif kind == "relu":
            x = np.maximum(x, 0.0)
        elif kind == "tanh":
            x = np.tanh(x)
        elif kind == "elu":
            x = np.where(x > 0, x, np.expm1(x))
        elif kind == "leakyrelu":
            x = np.where(x > 0, x, 0.01 * x)
        elif kind == "layernorm":
            mu, var = x.mean(-1, keepdims=True), x.var(-1, keepdims=True)
            x = (x - mu) / np.sqrt(var + layer["eps"]) * t[layer["weight"]] + t[layer["bias"]]
        elif kind == "residual":
            x = x + _forward(layer["body"], x, t)
        elif kind == "batchrenorm":
            x = (x - t[layer["mean"]]) / np.sqrt(t[layer["var"]] + layer["eps"]) * t[layer["scale"]] + t[
                layer["bias"]
            ]
        else:
            raise SarError(f"unknown layer type {kind!r} in the policy file; upgrade sar-rl")
        x = x.astype(np.float32)
    return x


@dataclass(frozen=True)
class ExportedPolicy:
    """A policy read by :func:`load_policy`: ``policy(obs)`` gives the action for one observation (or a
    batch), in the action space of :meth:`make_env`'s env (the synergy wrapper's for SAR-RL)."""

    path: Path
    meta: dict[str, Any]
    tensors: dict[str, np.ndarray]

    @property
    def env_id(self) -> str:
        return str(self.meta["env_id"])

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if not self.meta["normalize_obs"]:
            return obs
        from sar.agents import FrozenNormalizer

        t, m = self.tensors, self.meta
        return FrozenNormalizer(t["obs.mean"], t["obs.var"], 0.0, m["clip_obs"], m["epsilon"]).normalize_obs(
            obs
        )

    def __call__(self, obs: Any) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        x = self.normalize(obs).astype(np.float32)
        mean = _forward(self.meta["layers"], x, self.tensors).astype(np.float64)
        low, high = self.tensors["action.low"], self.tensors["action.high"]
        return low + 0.5 * (np.tanh(mean) + 1.0) * (high - low)

    def basis(self) -> Any:
        """The SynergyBasis of a SAR-RL policy, or None."""
        if self.meta["basis"] is None:
            return None
        from sar.synergies import Decoding, Space, SynergyBasis

        b = self.meta["basis"]
        arrays = {name: self.tensors[f"basis.{name}"] for name in _BASIS_ARRAYS}
        return SynergyBasis(
            **arrays, space=Space(b["space"]), decoding=Decoding(b["decoding"]), info=b["info"]
        )

    def make_env(self, env_id: str | None = None, phi: float | None = None) -> Any:
        """The env this policy acts in: ``env_id`` (default: its training env), through its synergy basis
        at its phi (or ``phi``) for SAR-RL."""
        from sar.envs import make_env
        from sar.wrappers import SynergyActionWrapper

        env = make_env(env_id or self.env_id)
        basis = self.basis()
        if basis is not None:
            b = self.meta["basis"]
            weight = b["phi"] if phi is None else phi
            env = SynergyActionWrapper(
                env, basis, weight, decoding=b["decoding"], task_specific=b["task_specific"]
            )
        return env


def load_policy(path: str | Path) -> ExportedPolicy:
    """Read a policy file written by ``sar export`` (nothing in it is executed: plain tensors and JSON)."""
    from safetensors import SafetensorError
    from safetensors.numpy import load_file, safe_open

    path = Path(path)
    if not path.is_file():
        raise SarError(f"{path}: no such policy file (write one with: sar export RUN -o {path.name})")
    try:
        with safe_open(str(path), framework="numpy") as f:
            meta = json.loads((f.metadata() or {}).get("sar", "{}"))
        tensors = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as exc:
        raise SarError(f"{path}: not a readable policy file ({exc})") from exc
    if meta.get("format") != FORMAT:
        raise SarError(f"{path}: not a sar policy file (written by sar export)")
    if int(meta.get("format_version", 0)) > FORMAT_VERSION:
        raise SarError(f"{path}: a newer policy format ({meta['format_version']}); upgrade sar-rl")
    return ExportedPolicy(path, meta, tensors)
