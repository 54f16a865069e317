"""G-CompACT's weight average (``--policy.ema_decay``): the warmed-up decay, checkpoints that hold
the average while training goes on with the raw weights, off by default, bad values named, and
``lerobot-train`` updating it after every optimizer step (checked against a run without it)."""

import os
import subprocess
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import pytest
import torch
from torch import nn

from lerobot_equicontact.errors import UserError
from lerobot_equicontact.policies.gcompact.ema import WARMUP, WeightAverage
from lerobot_equicontact.policies.gcompact.modeling_gcompact import GCompactPolicy

from test_gcompact import make_policy, tiny_config, training_batch
from test_gcompact_e2e import make_ee_dataset, tiny_train_cmd

torch.set_num_threads(1)


def test_the_average_follows_the_warmed_up_decay():
    torch.manual_seed(0)
    net = nn.Linear(3, 2)
    net.bias.requires_grad_(False)  # frozen weights are not averaged
    avg = WeightAverage(0.5)
    expected = None
    for n in range(6):
        with torch.no_grad():
            net.weight.add_(torch.randn_like(net.weight))
        avg.update(net)
        d = min(0.5, (1 + n) / (WARMUP + n))  # the update after n earlier ones (the first copies)
        expected = net.weight.detach().clone() if n == 0 else d * expected + (1 - d) * net.weight.detach()
        torch.testing.assert_close(avg.shadow["weight"], expected)
    assert set(avg.shadow) == {"weight"} and avg.updates == 6
    assert avg.decay_at(1) == pytest.approx(2 / (WARMUP + 1)) and avg.decay_at(10**6) == 0.5
    state = avg.state_dict_of(net)
    assert torch.equal(state["weight"], avg.shadow["weight"]) and torch.equal(state["bias"], net.bias)
    assert not torch.equal(state["weight"], net.weight)


def _train(policy, steps):
    opt = torch.optim.Adam(policy.parameters(), lr=1e-2)
    policy.train()
    for seed in range(steps):
        loss, _ = policy.forward(training_batch(2, seed))
        opt.zero_grad()
        loss.backward()
        opt.step()
        policy.update()


def test_checkpoints_hold_the_average_and_training_keeps_the_raw_weights(tmp_path):
    policy = make_policy(ema_decay=0.9)
    _train(policy, 5)
    raw = {k: v.clone() for k, v in policy.state_dict().items()}
    policy.save_pretrained(tmp_path)
    assert all(torch.equal(v, raw[k]) for k, v in policy.state_dict().items())  # saving swapped nothing in
    loaded = GCompactPolicy.from_pretrained(tmp_path)
    assert loaded.config.ema_decay == 0.9
    state = loaded.state_dict()
    shadow = policy.weight_average.shadow
    assert shadow and set(shadow) <= set(state)
    for k, v in state.items():
        assert torch.equal(v, shadow[k] if k in shadow else raw[k]), k
    assert any(not torch.equal(shadow[k], raw[k]) for k in shadow)
    # in eval mode (or at deployment) update() leaves the average alone
    loaded.eval()
    loaded.update()
    assert not loaded.weight_average.shadow


def test_off_by_default_checkpoints_hold_the_trained_weights(tmp_path):
    policy = make_policy()
    assert policy.config.ema_decay == 0.0 and policy.weight_average is None
    _train(policy, 2)
    policy.save_pretrained(tmp_path)
    loaded = GCompactPolicy.from_pretrained(tmp_path)
    for k, v in policy.state_dict().items():
        assert torch.equal(loaded.state_dict()[k], v), k


@pytest.mark.parametrize("value", [1.0, -0.1, float("nan")])
def test_bad_decay_names_the_flag(value):
    with pytest.raises(UserError, match="--policy.ema_decay"):
        tiny_config(ema_decay=value)


@pytest.mark.slow
def test_lerobot_train_updates_the_average_after_every_step(tmp_path):
    """Two ``lerobot-train`` runs, same seed and data, checkpoints after steps 1, 2, 3: the one with
    ``ema_decay`` saves the warmed-up average of the other's weights."""
    from safetensors.torch import load_file

    root = make_ee_dataset(tmp_path / "ds")
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    ckpts = {}
    for name, extra in (("raw", []), ("ema", ["--policy.ema_decay=0.9"])):
        out = tmp_path / name
        cmd = [*tiny_train_cmd(root, out, steps=3), "--save_freq=1", "--seed=3", *extra]
        run = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
        assert run.returncode == 0, run.stderr[-3000:]
        ckpts[name] = [load_file(Path(out, "checkpoints", f"{s:06d}", "pretrained_model", "model.safetensors"))
                       for s in (1, 2, 3)]
    trainable = {n for n, p in GCompactPolicy(tiny_config()).named_parameters() if p.requires_grad}
    raw, ema = ckpts["raw"], ckpts["ema"]
    avg = WeightAverage(0.9)
    for k in raw[0]:
        if k not in trainable:
            assert torch.equal(ema[0][k], raw[0][k]), k
            continue
        expected = raw[0][k]
        torch.testing.assert_close(ema[0][k], expected)
        for n in (1, 2):
            d = avg.decay_at(n)
            expected = d * expected + (1 - d) * raw[n][k]
            torch.testing.assert_close(ema[n][k], expected, rtol=1e-5, atol=1e-6)
    assert any(not torch.allclose(ema[2][k], raw[2][k]) for k in trainable)
