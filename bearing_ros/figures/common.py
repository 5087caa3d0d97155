"""What every figure module shares: matplotlib with the Agg backend (no display) and :func:`save_figure`."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

__all__ = ["plt", "save_figure"]


def save_figure(fig, path, dpi: int = 110):
    """Lay out ``fig``, write it to ``path`` (PNG at ``dpi``), close it and return ``path``."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
