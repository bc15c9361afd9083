"""The trace signals of the funnel laws (FC, ERC, the saturation-aware FC, BIR21, the sampled-data
FC): their channels, and a Python law's row of each sample from its ``signals``."""

from __future__ import annotations

from typing import Any


def channels(
    joints: list[str], mimo: bool, *, erc: bool = False, customer: bool = False, e_k: int = 0
) -> dict[str, list[str]]:
    """Trace name → channel labels: the error (and its norm for a MIMO funnel), the boundaries,
    gain and ψ per gain, ERC's error reference, the customer's funnel ∂F_des (before the
    widening), the ‖e_k‖ of ``e_k`` error variables, and the funnel and PI outputs."""
    gains = ["norm"] if mimo else joints
    out = {"funnel/error": [*joints, "norm"] if mimo else joints}
    for k in ("boundary_upper", "boundary_lower", "gain", "psi"):
        out[f"funnel/{k}"] = gains
    if erc:
        out["funnel/error_reference"] = joints
    if customer:
        out["funnel/boundary_customer"] = gains
    if e_k:
        out["funnel/e_k_norm"] = [f"e{k}_{g}" for k in range(1, e_k + 1) for g in gains]
    out["input/u_funnel"] = joints
    out["input/u_pi"] = joints
    return out


def row(ls: dict[str, Any], sig: dict[str, Any], r: int) -> None:
    """The law's signals ``ls`` of the last sample into row ``r`` of the traces :func:`channels`
    declared (``sig``)."""
    err = sig["funnel/error"]
    if err.shape[1] > ls["error"].shape[1]:  # MIMO: the error and its norm
        err[r, :-1] = ls["error"][0]
        err[r, -1] = ls["error_norm"][0, 0]
    else:
        err[r] = ls["error"][0]
    if "funnel/error_reference" in sig:  # ERC: its tube
        sig["funnel/boundary_upper"][r] = ls["boundary_upper"][0]
        sig["funnel/boundary_lower"][r] = ls["boundary_lower"][0]
        sig["funnel/error_reference"][r] = ls["error_reference"][0]
    else:
        sig["funnel/boundary_upper"][r] = ls["boundary"][0]
        sig["funnel/boundary_lower"][r] = -ls["boundary"][0]
    if "funnel/boundary_customer" in sig:
        sig["funnel/boundary_customer"][r] = ls["boundary_customer"][0]
    sig["funnel/gain"][r] = ls["gain"][0]
    sig["funnel/psi"][r] = ls["psi"][0]
    sig["input/u_funnel"][r] = ls["u"][0]
    sig["input/u_pi"][r] = ls["u_pi"][0]
    if "funnel/e_k_norm" in sig:
        sig["funnel/e_k_norm"][r] = ls["e_norms"][0]
