"""Preference objectives against their hand-derived forms, minimisers and gradients."""

from __future__ import annotations

import math

import pytest
import torch

from scppl.algorithms import objectives
from scppl.algorithms.objectives import OBJECTIVES, pair_stats

A_POS = torch.tensor([[0.3, -0.1]], dtype=torch.float64)
A_NEG = torch.tensor([[0.1, 0.2]], dtype=torch.float64)


def _minimise(name: str, beta: float, steps: int = 4000, **kw) -> torch.Tensor:
    """μ minimising the objective on one state (s⁺ = s⁻), by plain gradient descent."""
    mu = torch.zeros(1, 2, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.SGD([mu], lr=0.5)
    for _ in range(steps):
        opt.zero_grad()
        OBJECTIVES[name](mu, mu, A_POS, A_NEG, beta, **kw).sum().backward()
        opt.step()
    return mu.detach()


def test_hand_computed_values() -> None:
    mu = torch.zeros(1, 2)
    a_pos, a_neg = torch.tensor([[0.5, 0.0]]), torch.tensor([[1.0, 0.0]])
    # log π⁺ = −0.25, log π⁻ = −1
    cases = {
        "study": math.log1p(math.exp(-0.1 * 0.75)),
        "reference": math.log1p(math.exp(-0.1 * (-0.25 + 0.5))),
        "dpo": math.log1p(math.exp(-0.1 * 0.75)),  # reference log-probs 0
        "ipo": (0.75 - 1 / 0.2) ** 2,
        "slic": 1.0 - 0.75,
    }
    for name, expected in cases.items():
        got = OBJECTIVES[name](mu, mu, a_pos, a_neg, 0.1).item()
        assert got == pytest.approx(expected, abs=1e-6), name


@pytest.mark.parametrize("bias", [0.5, 0.25])
def test_reference_objective_is_maximised_at_its_closed_form(bias: float) -> None:
    mu = _minimise("reference", beta=1.0, bias=bias)
    expected = (A_POS - bias * A_NEG) / (1 - bias)  # 2a⁺ − a⁻ at b = 0.5
    torch.testing.assert_close(mu, expected, atol=1e-6, rtol=0)
    if bias == 0.5:
        torch.testing.assert_close(mu, 2 * A_POS - A_NEG, atol=1e-6, rtol=0)


def test_study_objective_has_a_gradient_of_constant_direction() -> None:
    direction = (A_POS - A_NEG) / (A_POS - A_NEG).norm()
    for point in ([0.0, 0.0], [0.9, -0.9], [-0.5, 0.7], [5.0, 5.0]):
        mu = torch.tensor([point], dtype=torch.float64, requires_grad=True)
        OBJECTIVES["study"](mu, mu, A_POS, A_NEG, 0.1).sum().backward()
        g = mu.grad
        assert g.norm() > 1e-4  # never vanishes ...
        # ... and always points against a⁺ − a⁻ (descent pushes μ along it, without bound)
        torch.testing.assert_close(-g / g.norm(), direction, atol=1e-9, rtol=0)


@pytest.mark.parametrize("beta", [1.0, 2.0])
def test_ipo_optimum_sits_at_its_target_margin(beta: float) -> None:
    mu = _minimise("ipo", beta=beta)
    margin = (-((mu - A_POS) ** 2).sum() + ((mu - A_NEG) ** 2).sum()).item()
    assert margin == pytest.approx(1 / (2 * beta), abs=1e-6)


def test_dpo_at_the_reference_policy_reads_log_2() -> None:
    mu = torch.tensor([[0.2, 0.4]])
    a_pos, a_neg = torch.tensor([[0.0, 0.1]]), torch.tensor([[0.5, -0.3]])
    lp, ln = -((mu - a_pos) ** 2).sum(-1), -((mu - a_neg) ** 2).sum(-1)
    loss = OBJECTIVES["dpo"](mu, mu, a_pos, a_neg, 3.0, ref_pos=lp, ref_neg=ln)
    assert loss.item() == pytest.approx(math.log(2), abs=1e-6)


def test_slic_hinge_is_flat_beyond_its_margin() -> None:
    mu = A_POS.clone().requires_grad_(True)  # margin ‖a⁺ − a⁻‖² = 0.13 < 1: active
    OBJECTIVES["slic"](mu, mu, A_POS, A_NEG, 0.1).sum().backward()
    assert mu.grad.norm() > 0
    far = (A_POS + 5 * (A_POS - A_NEG)).requires_grad_(True)  # margin > 1: inactive
    loss = OBJECTIVES["slic"](far, far, A_POS, A_NEG, 0.1).sum()
    loss.backward()
    assert loss.item() == 0.0 and far.grad.abs().max() == 0.0


@pytest.mark.parametrize("name", sorted(OBJECTIVES))
def test_gradients_match_finite_differences(name: str) -> None:
    gen = torch.Generator().manual_seed(0)
    mu_pos = torch.rand(4, 2, generator=gen, dtype=torch.float64).requires_grad_(True)
    mu_neg = torch.rand(4, 2, generator=gen, dtype=torch.float64).requires_grad_(True)
    a_pos = torch.rand(4, 2, generator=gen, dtype=torch.float64) * 2 - 1
    a_neg = torch.rand(4, 2, generator=gen, dtype=torch.float64) * 2 - 1
    ref = torch.rand(4, generator=gen, dtype=torch.float64) - 1
    fn = OBJECTIVES[name]

    def f(mp: torch.Tensor, mn: torch.Tensor) -> torch.Tensor:
        return fn(mp, mn, a_pos, a_neg, 0.7, ref_pos=ref, ref_neg=ref * 0.5)

    assert torch.autograd.gradcheck(f, (mu_pos, mu_neg), eps=1e-6, atol=1e-6)


def test_pair_stats_by_hand() -> None:
    mu = torch.tensor([[0.0, 0.0], [1.0, 0.0]])
    a_pos = torch.tensor([[0.1, 0.0], [0.0, 0.0]])
    a_neg = torch.tensor([[0.5, 0.0], [0.9, 0.0]])
    # pair 1: lp = −0.01, ln = −0.25 (preferred); pair 2: lp = −1, ln = −0.01 (not)
    stats = pair_stats(mu, mu, a_pos, a_neg)
    assert stats["pref_acc"] == 0.5
    assert stats["pref_margin"] == pytest.approx((0.24 - 0.99) / 2, abs=1e-6)
    assert stats["pos_err"] == pytest.approx((0.1 + 1.0) / 2, abs=1e-6)


def test_unknown_objective_names_the_choices() -> None:
    with pytest.raises(ValueError, match="pref_objective must be one of"):
        objectives.get("kto")
