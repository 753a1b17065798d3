"""Every preference objective of PPL / SC-PPL in one place, each a small function of one batch.

Notation (normalised actions, fixed-variance Gaussian policy as in the PPL reference code):
``log π(a|s) = −‖μ(s) − a‖²``. A pair is a positive (s⁺, a⁺) and a negative (s⁻, a⁻); with
the study's pairs s⁺ = s⁻. Each objective takes ``mu_pos = μ(s⁺)``, ``mu_neg = μ(s⁻)``,
``a_pos``, ``a_neg`` (all (B, 2)) and ``beta`` and returns the per-pair loss (B,); the
learner averages it. With ``lp = log π(a⁺|s⁺)`` and ``ln = log π(a⁻|s⁻)``:

- ``study`` (the study's Eq. 5): ``−log σ(β (lp − ln))``. On one state the logit is
  ``β(2μ·(a⁺ − a⁻) + ‖a⁻‖² − ‖a⁺‖²)``, linear in μ: its gradient never vanishes and pushes μ
  to the action bounds along a⁺ − a⁻, wherever a⁺ lies.
- ``reference`` (``biased_bce_with_logits`` of the PPL code, bias b = 0.5):
  ``−log σ(β (lp − b · ln))``. On one state, ``lp − b·ln`` is concave in μ for b < 1 with its
  maximum at ``μ* = (a⁺ − b a⁻) / (1 − b)`` (``2a⁺ − a⁻`` at b = 0.5): bounded, and it moves
  with a⁺, so better positives (SC-PPL's) change where μ goes.
- ``dpo`` (Rafailov et al. 2023): ``−log σ(β ((lp − lp_ref) − (ln − ln_ref)))`` against a
  frozen reference policy's log-probabilities (``ref_pos``, ``ref_neg``, stored with each
  pair). Which reference the learner uses is its choice (PPL/SC-PPL: the novice frozen at the
  first takeover, see :mod:`scppl.algorithms.ppl`).
- ``ipo`` (Azar et al. 2023): ``(h − 1/(2β))²`` with ``h = (lp − lp_ref) − (ln − ln_ref)``:
  a squared loss whose optimum sits at the target margin ``h = 1/(2β)`` instead of h → ∞.
- ``slic`` (SLiC-HF, Zhao et al. 2023): the calibration hinge ``max(0, δ − (lp − ln))`` with
  margin δ = 1 (its paper's default); β does not enter. The BC term of the learner is
  SLiC-HF's regulariser towards the expert.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import torch
import torch.nn.functional as F

from scppl.policy import log_prob

REFERENCE_BIAS = 0.5
"""The PPL code's ``bias`` of ``biased_bce_with_logits``."""
SLIC_MARGIN = 1.0
"""SLiC-HF's calibration margin δ."""


class Objective(Protocol):
    """``loss(mu_pos, mu_neg, a_pos, a_neg, beta, *, ref_pos, ref_neg, bias) → (B,)``."""

    def __call__(
        self,
        mu_pos: torch.Tensor,
        mu_neg: torch.Tensor,
        a_pos: torch.Tensor,
        a_neg: torch.Tensor,
        beta: float,
        *,
        ref_pos: torch.Tensor | None = None,
        ref_neg: torch.Tensor | None = None,
        bias: float = REFERENCE_BIAS,
    ) -> torch.Tensor: ...


def _terms(
    mu_pos: torch.Tensor, mu_neg: torch.Tensor, a_pos: torch.Tensor, a_neg: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    return log_prob(mu_pos, a_pos), log_prob(mu_neg, a_neg)


def _ratio(
    lp: torch.Tensor, ln: torch.Tensor, ref_pos: torch.Tensor | None, ref_neg: torch.Tensor | None
) -> torch.Tensor:
    """``(lp − lp_ref) − (ln − ln_ref)``; a missing reference counts as 0 (reference-free)."""
    h = lp - ln
    if ref_pos is not None:
        h = h - ref_pos
    if ref_neg is not None:
        h = h + ref_neg
    return h


def study(mu_pos, mu_neg, a_pos, a_neg, beta, *, ref_pos=None, ref_neg=None, bias=REFERENCE_BIAS):
    """The study's Eq. 5: ``−log σ(β (log π(a⁺|s⁺) − log π(a⁻|s⁻)))``."""
    lp, ln = _terms(mu_pos, mu_neg, a_pos, a_neg)
    return F.softplus(-beta * (lp - ln))


def reference(
    mu_pos, mu_neg, a_pos, a_neg, beta, *, ref_pos=None, ref_neg=None, bias=REFERENCE_BIAS
):
    """The PPL code's biased form: ``−log σ(β (log π(a⁺|s⁺) − bias · log π(a⁻|s⁻)))``."""
    lp, ln = _terms(mu_pos, mu_neg, a_pos, a_neg)
    return F.softplus(-beta * (lp - bias * ln))


def dpo(mu_pos, mu_neg, a_pos, a_neg, beta, *, ref_pos=None, ref_neg=None, bias=REFERENCE_BIAS):
    """DPO: ``−log σ(β h)``, ``h = (lp − lp_ref) − (ln − ln_ref)``."""
    lp, ln = _terms(mu_pos, mu_neg, a_pos, a_neg)
    return F.softplus(-beta * _ratio(lp, ln, ref_pos, ref_neg))


def ipo(mu_pos, mu_neg, a_pos, a_neg, beta, *, ref_pos=None, ref_neg=None, bias=REFERENCE_BIAS):
    """IPO: ``(h − 1/(2β))²``, minimised at the target margin ``h = 1/(2β)``."""
    lp, ln = _terms(mu_pos, mu_neg, a_pos, a_neg)
    return (_ratio(lp, ln, ref_pos, ref_neg) - 1.0 / (2.0 * beta)) ** 2


def slic(mu_pos, mu_neg, a_pos, a_neg, beta, *, ref_pos=None, ref_neg=None, bias=REFERENCE_BIAS):
    """SLiC-HF's calibration hinge ``max(0, δ − (lp − ln))`` (δ = :data:`SLIC_MARGIN`)."""
    lp, ln = _terms(mu_pos, mu_neg, a_pos, a_neg)
    return torch.clamp(SLIC_MARGIN - (lp - ln), min=0.0)


OBJECTIVES: dict[str, Callable[..., torch.Tensor]] = {
    "study": study,
    "reference": reference,
    "dpo": dpo,
    "ipo": ipo,
    "slic": slic,
}
"""Objective name (``--pref-objective``) → loss function."""
NEEDS_REFERENCE_POLICY = frozenset({"dpo", "ipo"})
"""Objectives that compare against a frozen reference policy's log-probabilities."""


def get(name: str) -> Callable[..., torch.Tensor]:
    """The objective called ``name``; ``ValueError`` naming the choices otherwise."""
    try:
        return OBJECTIVES[name]
    except KeyError:
        raise ValueError(
            f"pref_objective must be one of {sorted(OBJECTIVES)}, got {name!r}"
        ) from None


@torch.no_grad()
def pair_stats(
    mu_pos: torch.Tensor, mu_neg: torch.Tensor, a_pos: torch.Tensor, a_neg: torch.Tensor
) -> dict[str, float]:
    """What the loss value hides (at μ = a⁺ the study loss still reads log(1 + e^{−β‖a⁺−a⁻‖²})).

    - ``pref_acc``: share of pairs with ``log π(a⁺|s⁺) > log π(a⁻|s⁻)``;
    - ``pref_margin``: mean ``log π(a⁺|s⁺) − log π(a⁻|s⁻)``;
    - ``pos_err``: mean ``‖μ(s⁺) − a⁺‖`` (normalised action units).
    """
    lp, ln = _terms(mu_pos, mu_neg, a_pos, a_neg)
    return {
        "pref_acc": float((lp > ln).float().mean()),
        "pref_margin": float((lp - ln).mean()),
        "pos_err": float((mu_pos - a_pos).norm(dim=-1).mean()),
    }
