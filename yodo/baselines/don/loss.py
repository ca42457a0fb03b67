"""DON's pixelwise contrastive loss (Schmidt, Newcombe and Fox 2017; Florence et al. 2018):
matches pulled together, non-matches pushed at least the margin M apart,

    L = mean_matches ||d_a - d_b||^2 + sum_nonmatches max(0, M - ||d_a - d_b||)^2 / N_hard,

N_hard the non-matches still inside the margin (DON's hard-negative scaling; the term is 0 when
there are none).
"""

from __future__ import annotations

import torch


def contrastive_loss(da: torch.Tensor, db: torch.Tensor, match_a, match_b, non_a, non_b,
                     margin: float) -> dict[str, torch.Tensor]:
    """da, db: (D, P) descriptors of two crops' pixels; the rest: flat pixel indices."""
    zero = da.new_zeros(())
    m = ((da[:, match_a] - db[:, match_b]) ** 2).sum(0).mean() if len(match_a) else zero
    if len(non_a):
        dist = (da[:, non_a] - db[:, non_b]).pow(2).sum(0).clamp_min(1e-12).sqrt()
        hinge = (margin - dist).clamp_min(0.0)
        hard = int((hinge > 0).sum())
        nm = (hinge ** 2).sum() / hard if hard else zero
    else:
        nm = zero
    return dict(loss=m + nm, match=m, nonmatch=nm)
