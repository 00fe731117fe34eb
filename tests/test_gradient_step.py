"""The recipe's optimiser step: grad-norm clip, and a skipped step where the loss or the gradient is not finite."""

from __future__ import annotations

import copy
import math

import pytest
import torch

from areapo_torchrl.training.gradient_step import gradient_step


def _model_and_adam() -> tuple[torch.nn.Linear, torch.optim.Adam]:
    torch.manual_seed(0)
    model = torch.nn.Linear(3, 2)
    optimizer = torch.optim.Adam(model.parameters(), lr=0.1)
    return model, optimizer


def test_a_finite_step_clips_the_global_gradient_norm_and_steps():
    model, optimizer = _model_and_adam()
    sgd = torch.optim.SGD(model.parameters(), lr=1.0)
    before = [p.detach().clone() for p in model.parameters()]
    loss = 1e3 * model(torch.ones(4, 3)).sum()
    assert gradient_step(loss, sgd, model.parameters(), max_grad_norm=0.5)
    step = torch.cat([(b - p.detach()).flatten() for b, p in zip(before, model.parameters())])
    assert step.norm().item() == pytest.approx(0.5, rel=1e-5)  # lr 1: the step is the clipped gradient
    assert gradient_step(model(torch.ones(1, 3)).sum(), optimizer, model.parameters(), 10.0)
    assert len(optimizer.state) == 2


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_non_finite_loss_or_gradient_skips_the_step_and_changes_nothing(bad, caplog):
    model, optimizer = _model_and_adam()
    gradient_step(model(torch.ones(2, 3)).sum(), optimizer, model.parameters(), 10.0)  # Adam has moments now
    weights, moments = copy.deepcopy(model.state_dict()), copy.deepcopy(optimizer.state_dict())
    poisoned = torch.ones(2, 3)
    poisoned[0, 0] = bad
    with caplog.at_level("WARNING"):
        assert not gradient_step(model(poisoned).sum(), optimizer, model.parameters(), 10.0)
        # a finite loss (0) whose gradient is not: d√u/du = inf at u = 0
        out = model(torch.ones(1, 3)).sum()
        assert not gradient_step((out - out.detach()).sqrt(), optimizer, model.parameters(), 10.0)
    assert "skipped an optimiser step" in caplog.text
    for key, value in model.state_dict().items():
        assert torch.equal(value, weights[key]), key
    for index, state in optimizer.state_dict()["state"].items():
        for key, value in state.items():
            assert torch.equal(value, moments["state"][index][key]), key
    assert all(p.grad is None for p in model.parameters())
