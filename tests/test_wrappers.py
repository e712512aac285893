"""SynergyActionWrapper arithmetic on an env that echoes the action it receives."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from conftest import EchoEnv, SigmoidEchoEnv, mixed_sources
from sar import SynergyActionWrapper, SynergyBasis, blend
from sar.actuation import myosuite_sigmoid, probe_transform

pytestmark = pytest.mark.core  # needs only the core install (README, Install)


@pytest.fixture(scope="module")
def basis() -> SynergyBasis:
    data, _, _ = mixed_sources()
    return SynergyBasis.fit(data, 6, space="action")  # decodes straight to actions


def test_blend_by_numbers():
    low, high = np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 2.0])
    out = blend(np.array([0.5, 1.0, 1.0]), np.array([-1.0, 0.0, 1.0]), 0.66, low, high)
    # a_O of the third entry maps from [-1, 1] onto [0, 2]: +1 -> 2
    np.testing.assert_allclose(out, [0.66 * 0.5 - 0.34, 0.66, 0.66 + 0.34 * 2.0])
    np.testing.assert_allclose(blend(np.array([3.0]), np.array([1.0]), 1.0, low[:1], high[:1]), [1.0])
    np.testing.assert_allclose(blend(np.array([3.0]), np.array([0.2]), 0.0, low[:1], high[:1]), [0.2])


def test_phi_one_sends_decoded_synergies(basis):
    env = SynergyActionWrapper(EchoEnv(-5.0, 5.0), basis, phi=1.0)
    assert env.action_space.shape == (6,)
    env.reset(seed=0)
    z = np.linspace(-1, 1, 6)
    obs, *_ = env.step(z)
    np.testing.assert_allclose(obs, basis.decode(z), atol=1e-6)


def test_phi_blend_and_zero(basis):
    inner = EchoEnv(-5.0, 5.0)
    env = SynergyActionWrapper(inner, basis, phi=0.66)
    assert env.action_space.shape == (6 + 39,)
    env.reset(seed=0)
    z, a_o = np.full(6, 0.3), np.linspace(-1, 1, 39)
    obs, *_ = env.step(np.concatenate([z, a_o]))
    np.testing.assert_allclose(obs, 0.66 * basis.decode(z) + 0.34 * 5.0 * a_o, atol=1e-5)
    env.phi = 0.0
    obs, *_ = env.step(np.concatenate([z, a_o]))
    np.testing.assert_allclose(obs, 5.0 * a_o, atol=1e-5)
    assert inner.received[-1].dtype == np.float32


def test_output_is_clipped_to_env_bounds(basis):
    env = SynergyActionWrapper(EchoEnv(0.0, 0.1), basis, phi=0.5)
    env.reset()
    obs, *_ = env.step(np.concatenate([np.ones(6), np.ones(39)]))
    assert obs.min() >= 0.0 and obs.max() <= np.float32(0.1)
    assert np.any(obs == np.float32(0.1))


def test_policy_actions_outside_unit_box_are_clipped(basis):
    env = SynergyActionWrapper(EchoEnv(-5.0, 5.0), basis, phi=1.0)
    np.testing.assert_allclose(env.action(np.full(6, 7.0)), env.action(np.ones(6)))


def test_dimension_mismatch_is_refused_with_both_numbers(basis):
    with pytest.raises(ValueError, match="basis has 39 muscles but the env's action has 80"):
        SynergyActionWrapper(EchoEnv(dim=80), basis)


def test_wrong_action_shape_and_bad_phi(basis):
    env = SynergyActionWrapper(EchoEnv(), basis, phi=0.5)
    with pytest.raises(ValueError, match="shape"):
        env.action(np.zeros(6))
    for bad in (-0.1, 1.5, float("nan"), "high"):
        with pytest.raises(ValueError, match="phi"):
            env.phi = bad
    with pytest.raises(ValueError, match="phi"):
        SynergyActionWrapper(EchoEnv(), basis, phi=2.0)


def test_phi_can_be_lowered_only_with_task_specific_entries(basis):
    plain = SynergyActionWrapper(EchoEnv(), basis, phi=1.0)
    with pytest.raises(ValueError, match="task_specific=True"):
        plain.phi = 0.5
    wide = SynergyActionWrapper(EchoEnv(), basis, phi=1.0, task_specific=True)
    assert wide.action_space.shape == (45,)
    a = np.concatenate([np.zeros(6), np.ones(39)])
    first = wide.action(a)
    wide.phi = 0.5
    assert not np.allclose(first, wide.action(a))


def test_inverse_decoding_through_a_sigmoid_env():
    data, _, _ = mixed_sources()
    act_basis = SynergyBasis.fit(np.clip(data, 0, 1), 6)  # activation space, inverse decoding
    inner = SigmoidEchoEnv()
    env = SynergyActionWrapper(inner, act_basis, phi=1.0)
    z = np.full(6, 0.1)
    sent = env.action(z)
    target = np.clip(act_basis.decode(z), myosuite_sigmoid(-1.0), myosuite_sigmoid(1.0))
    np.testing.assert_allclose(myosuite_sigmoid(sent.astype(np.float64)), target, atol=1e-5)
    direct = SynergyActionWrapper(SigmoidEchoEnv(), act_basis, phi=1.0, decoding="direct")
    np.testing.assert_allclose(direct.action(z), np.clip(act_basis.decode(z), -1, 1), atol=1e-6)


def test_probe_identifies_sigmoid_identity_and_refuses_unknown():
    sig = probe_transform(SigmoidEchoEnv())
    assert sig.sigmoid.all()
    np.testing.assert_allclose(sig.control_low, myosuite_sigmoid(-1.0))
    ident = probe_transform(SigmoidEchoEnv(sigmoid=False))
    assert ident.is_identity
    with pytest.raises(ValueError, match="does not know"):
        probe_transform(SigmoidEchoEnv(fn=lambda a: a**3))
    inner = SigmoidEchoEnv()
    inner.data.ctrl[:] = 0.42
    probe_transform(inner)
    assert np.all(inner.data.ctrl == 0.42)  # restored


def test_transform_inverse_by_numbers():
    t = probe_transform(SigmoidEchoEnv(dim=3))
    # activation 0.01 is reachable (>= 0.00055): the inverse action reproduces it exactly
    a = t.to_action(np.array([0.01, 0.5, 0.99]))
    np.testing.assert_allclose(t.to_control(a)[:2], [0.01, 0.5], atol=1e-9)
    assert a[2] == 1.0  # 0.99 is above the reachable 0.924: clipped to the top action
    assert myosuite_sigmoid(0.01) == pytest.approx(0.0795, abs=1e-3)  # the reference's distortion


def test_wrapper_pickles(basis):
    env = SynergyActionWrapper(SigmoidEchoEnv(), SynergyBasis.fit(np.clip(mixed_sources()[0], 0, 1), 6), 0.66)
    clone = pickle.loads(pickle.dumps(env))
    a = np.random.default_rng(0).uniform(-1, 1, env.action_space.shape)
    np.testing.assert_array_equal(clone.action(a), env.action(a))
    assert clone.phi == 0.66


def test_usage_is_the_mean_absolute_synergy_action_since_the_last_call(basis):
    env = SynergyActionWrapper(EchoEnv(0.0, 1.0), basis, phi=1.0)
    assert env.take_usage() is None  # nothing stepped yet
    env.reset()
    n = basis.n_synergies
    first, second = np.full(n, 0.5), -np.full(n, 0.25)
    first[0], second[0] = 2.0, 0.0  # clipped to 1 like the action itself
    env.step(first.astype(np.float32))
    env.step(second.astype(np.float32))
    expected = (np.minimum(np.abs(first), 1.0) + np.abs(second)) / 2
    np.testing.assert_allclose(env.take_usage(), expected, atol=1e-6)
    assert env.take_usage() is None  # reset by the call
