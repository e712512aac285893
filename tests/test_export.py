"""`sar export` / sar.load_policy: a pickle-free policy file that acts as the run itself does."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sar import load_policy
from sar.agents import AgentConfig
from sar.export import export_run
from sar.runconfig import TrainConfig
from sar.runs import Run

BASIS = Path(__file__).parent.parent / "docs/results/reorient-quick/seed0/synergies/synergies.npz"
NETS = {
    "sac": {"net_arch": (32, 32)},
    "crossq": {"net_arch": (32, 32), "critic_arch": (64, 64)},
    "simba": {"net_arch": (16,), "critic_arch": (32, 32)},
}


def _observations(env, n: int = 40) -> np.ndarray:
    obs, _ = env.reset(seed=3)
    out = []
    for _ in range(n):
        out.append(obs)
        obs, *_ = env.step(env.action_space.sample())
    return np.array(out)


@pytest.mark.myosuite
@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "crossq", "simba"])
def test_an_exported_policy_gives_the_runs_actions(algo, tmp_path):
    from sar.train import train

    agent = replace(
        AgentConfig(algo=algo, learning_starts=100, batch_size=32, buffer_size=2000), **NETS[algo]
    )
    cfg = TrainConfig("myoHandReorient8-v0", 300, method="sar", synergies=str(BASIS), phi=0.66, agent=agent)
    run = train(cfg, tmp_path / "run")
    path = export_run(run, tmp_path / "policy.safetensors")
    assert path.read_bytes()[:8] != b"\x80\x04\x95"  # not a pickle; safetensors: a length, then JSON
    policy = load_policy(path)
    own = Run.open(run).policy()
    env = policy.make_env()
    try:
        observations = _observations(env)
        for obs in observations:
            np.testing.assert_allclose(policy(obs), own(obs), atol=2e-5, rtol=1e-5)
        assert env.action_space.shape == Run.open(run).make_env().action_space.shape  # the wrapper's
    finally:
        env.close()
    basis = policy.basis()
    assert basis.equals(Run.open(run).basis())
    # the same policy as ONNX, from the run and converted from the file, run by onnxruntime (MyoSuite's)
    import onnxruntime

    for source in (run, path):
        onnx_path = export_run(source, tmp_path / f"from-{Path(source).name}.onnx")
        session = onnxruntime.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
        action, synergy = session.run(None, {"observation": observations.astype(np.float32)})
        expected = np.stack([policy(obs) for obs in observations])
        np.testing.assert_allclose(action, expected, atol=2e-5, rtol=1e-5)
        n = basis.n_synergies
        np.testing.assert_allclose(synergy, basis.decode(np.clip(expected[:, :n], -1, 1)), atol=1e-4)


@pytest.mark.myosuite
@pytest.mark.slow
def test_sar_export_and_eval_of_the_file_from_the_cli(tmp_path):
    from sar.train import train

    agent = AgentConfig(learning_starts=100, batch_size=32, buffer_size=2000, net_arch=(32, 32))
    run = train(TrainConfig("myoHandReorient8-v0", 200, agent=agent), tmp_path / "run")
    sar = [sys.executable, "-m", "sar.cli"]
    out = subprocess.run([*sar, "export", str(run), "-o", str(tmp_path / "p.safetensors")],
                         capture_output=True, text=True)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "sar.load_policy" in out.stdout
    ev = subprocess.run([*sar, "eval", str(tmp_path / "p.safetensors"), "--episodes", "3"],
                        capture_output=True, text=True)  # fmt: skip
    assert ev.returncode == 0, ev.stderr
    record = json.loads((tmp_path / "p.safetensors.myoHandReorient8-v0.json").read_text())
    assert len(record["episodes"]) == 3
    policy_file = str(tmp_path / "p.safetensors")
    ignored = subprocess.run([*sar, "eval", policy_file, "--checkpoint", "--workers", "2"],
                             capture_output=True, text=True)  # fmt: skip
    assert ignored.returncode == 2  # a run directory's options are refused, not silently dropped
    assert "--checkpoint and --workers apply to a run directory" in ignored.stderr.strip().splitlines()[-1]
    policy = str(tmp_path / "p.safetensors")
    onnx = subprocess.run([*sar, "export", policy, "-o", str(tmp_path / "p.onnx")],
                          capture_output=True, text=True)  # fmt: skip
    assert onnx.returncode == 0 and "onnxruntime.InferenceSession" in onnx.stdout, onnx.stderr
    again = subprocess.run([*sar, "export", policy, "-o", str(tmp_path / "q.safetensors")],
                           capture_output=True, text=True)  # fmt: skip
    assert again.returncode == 2 and "is a policy file already" in again.stderr.strip().splitlines()[-1]
    bad = subprocess.run(
        [*sar, "export", str(run), "-o", str(tmp_path / "p.zip")], capture_output=True, text=True
    )
    assert bad.returncode == 2
    assert "give a .safetensors (or .onnx) file" in bad.stderr.strip().splitlines()[-1]


def test_a_file_that_is_not_a_policy_is_refused(tmp_path):
    with pytest.raises(ValueError, match="no such policy file"):
        load_policy(tmp_path / "missing.safetensors")
    (tmp_path / "junk.safetensors").write_bytes(b"\x00" * 64)
    with pytest.raises(ValueError, match="not a readable policy file"):
        load_policy(tmp_path / "junk.safetensors")
