"""Evaluation split across worker processes gives the records of one process (sar.evalpool)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import mixed_sources
from sar.agents import AgentConfig
from sar.runconfig import Method, TrainConfig

# the paper's widths: at these sizes a forward's sums differ with torch's thread count
PAPER_WIDTHS = AgentConfig(learning_starts=100, net_arch=(400, 300), batch_size=64, buffer_size=5000)


@pytest.mark.myosuite
@pytest.mark.slow
def test_two_workers_give_the_records_of_one_process_in_index_order(tmp_path):
    from sar.evaluate import evaluate
    from sar.runs import Run, evaluate_run
    from sar.synergies import SynergyBasis
    from sar.train import train

    data = np.clip(mixed_sources(k=6, muscles=39, frames=2000)[0] * 0.1 + 0.3, 0, 1)
    basis = SynergyBasis.fit(data, 5).save(tmp_path / "synergies.npz")
    config = TrainConfig(
        "myoHandReorient8-v0", 300, Method.SAR, agent=PAPER_WIDTHS, synergies=str(basis), checkpoint_every=300
    )
    run = Run.open(train(config, tmp_path / "run"))
    env = "myoHandReorient100-v0"
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(2)  # as on a 2-core machine; each worker runs one thread
    try:
        serial = evaluate_run(run, env, episodes=60, seed=7, output=tmp_path / "serial.json")
        assert torch.get_num_threads() == 2  # one thread while evaluating, the caller's after
    finally:
        torch.set_num_threads(threads)
    split = evaluate_run(run, env, episodes=60, seed=7, output=tmp_path / "split.json", workers=2)
    assert split.episodes == serial.episodes  # 3 blocks of 25, 25 and 10 episodes, back in order
    assert split.scored == serial.scored and split.summary() == serial.summary()
    assert len({e.episode_return for e in serial.episodes}) > 30  # 60 different episodes, not one
    # each episode is fixed by its index alone: any subset gives the same records
    policy, wrapped = run.policy(), run.make_env(env)
    part = evaluate(policy, wrapped, 60, 7, indices=[41, 5, 17])
    assert part.episodes == tuple(serial.episodes[i] for i in (41, 5, 17))
    wrapped.close()
