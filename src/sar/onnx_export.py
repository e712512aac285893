"""A policy file as an ONNX graph, for use outside Python (``sar export RUN -o policy.onnx``).

The graph is built with the ``onnx`` package's own builder (``onnx.helper``) from the layer list of a
``sar export`` file, not traced from torch: the layers are few and fixed (those :mod:`sar.export` writes), so
the graph is the same forward pass :func:`sar.load_policy` computes in numpy, with no exporter in between and
no torch needed to convert a shared .safetensors file. Opset 17 (its LayerNormalization) and IR version 8,
which every onnxruntime since 1.14 reads.

Inputs and outputs (float32, a batch first):
  ``observation`` (B, obs) -> ``action`` (B, A): the deterministic action in the policy's action space (the
  synergy wrapper's for SAR-RL: ``[a_N]`` or ``[a_N, a_O]`` in [-1, 1]), as ``load_policy(path)(obs)``.
  For SAR-RL also ``synergy`` (B, M): SAR(a_N), the basis' decoding of the clipped synergistic entries
  (``basis.decode(clip(a_N, -1, 1))``, in the basis' space, e.g. muscle activations), before the env's
  actuation map, the phi blend with a_O and the action bounds, which the wrapper applies
  (:mod:`sar.wrappers`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sar.errors import SarError
from sar.files import write_bytes_atomically

if TYPE_CHECKING:
    from sar.export import ExportedPolicy

OPSET = 17
IR_VERSION = 8


class _Graph:
    """Nodes and constants of one graph, with fresh names."""

    def __init__(self) -> None:
        self.nodes: list[Any] = []
        self.constants: list[Any] = []
        self._count = 0

    def name(self, stem: str) -> str:
        self._count += 1
        return f"{stem}_{self._count}"

    def const(self, value: Any, stem: str = "c", dtype: Any = np.float32) -> str:
        from onnx import numpy_helper

        name = self.name(stem)
        self.constants.append(numpy_helper.from_array(np.asarray(value, dtype=dtype), name))
        return name

    def op(self, kind: str, *inputs: str, out: str | None = None, **attrs: Any) -> str:
        from onnx import helper

        out = out or self.name(kind.lower())
        self.nodes.append(helper.make_node(kind, list(inputs), [out], **attrs))
        return out


def _layers(g: _Graph, layers: list[dict[str, Any]], x: str, t: dict[str, np.ndarray]) -> str:
    """The ONNX nodes of :func:`sar.export._forward`."""
    for layer in layers:
        kind = layer["type"]
        if kind == "linear":
            inputs = [x, g.const(t[layer["weight"]], "weight")]
            if "bias" in layer:
                inputs.append(g.const(t[layer["bias"]], "bias"))
            x = g.op("Gemm", *inputs, transB=1)
        elif kind in ("relu", "tanh"):
            x = g.op(kind.capitalize(), x)
        elif kind == "elu":
            x = g.op("Elu", x, alpha=1.0)
        elif kind == "leakyrelu":
            x = g.op("LeakyRelu", x, alpha=0.01)
        elif kind == "layernorm":
            scale, bias = g.const(t[layer["weight"]]), g.const(t[layer["bias"]])
            x = g.op("LayerNormalization", x, scale, bias, axis=-1, epsilon=float(layer["eps"]))
        elif kind == "residual":
            x = g.op("Add", x, _layers(g, layer["body"], x, t))
        elif kind == "batchrenorm":  # running statistics: an affine map per feature
            a = t[layer["scale"]] / np.sqrt(t[layer["var"]] + layer["eps"])
            b = t[layer["bias"]] - t[layer["mean"]] * a
            x = g.op("Add", g.op("Mul", x, g.const(a)), g.const(b))
        else:
            raise SarError(f"cannot write a {kind!r} layer to ONNX; upgrade sar-rl")
    return x


def write_onnx(policy: ExportedPolicy, output: str | Path) -> Path:
    """Write ``policy`` (from :func:`sar.load_policy` or :func:`sar.export.export_run`) as ONNX."""
    try:
        import onnx
        from onnx import TensorProto, helper
    except ImportError:
        raise SarError(
            "ONNX export needs the onnx package: pip install -e '.[onnx]' in your clone of sar"
        ) from None
    t, meta = policy.tensors, policy.meta
    g = _Graph()
    obs_dim = int(t["obs.mean"].shape[-1])
    x = "observation"
    if meta["normalize_obs"]:
        std = np.sqrt(t["obs.var"] + meta["epsilon"])
        x = g.op("Div", g.op("Sub", x, g.const(t["obs.mean"], "obs_mean")), g.const(std, "obs_std"))
        x = g.op("Clip", x, g.const(-meta["clip_obs"]), g.const(meta["clip_obs"]))
    mean = _layers(g, meta["layers"], x, t)
    low, high = t["action.low"], t["action.high"]
    half, mid = g.const(0.5 * (high - low), "half_range"), g.const(0.5 * (high + low), "mid")
    action = g.op("Add", g.op("Mul", g.op("Tanh", mean), half), mid, out="action")
    outputs = [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", int(low.shape[-1])])]
    basis = policy.basis()
    if basis is not None:
        n = basis.n_synergies
        a_n = g.op("Slice", action, g.const([0], "starts", np.int64), g.const([n], "ends", np.int64),
                   g.const([1], "axes", np.int64))  # fmt: skip
        z = g.op("Clip", a_n, g.const(-1.0), g.const(1.0))
        offset = basis.decode(np.zeros(n))  # decode is affine: z @ matrix + offset
        matrix = basis.decode(np.eye(n)) - offset
        decoded = g.op("MatMul", z, g.const(matrix, "decode"))
        g.op("Add", decoded, g.const(offset, "decode_offset"), out="synergy")
        outputs.append(
            helper.make_tensor_value_info("synergy", TensorProto.FLOAT, ["batch", basis.n_muscles])
        )
    graph = helper.make_graph(
        g.nodes,
        f"sar policy for {meta['env_id']}",
        [helper.make_tensor_value_info("observation", TensorProto.FLOAT, ["batch", obs_dim])],
        outputs,
        initializer=g.constants,
    )
    model = helper.make_model(
        graph, opset_imports=[helper.make_opsetid("", OPSET)], ir_version=IR_VERSION, producer_name="sar-rl"
    )
    helper.set_model_props(
        model, {"env_id": policy.env_id, "method": str(meta["method"]), "step": str(meta["step"])}
    )
    onnx.checker.check_model(model, full_check=True)
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    return write_bytes_atomically(output, model.SerializeToString())
