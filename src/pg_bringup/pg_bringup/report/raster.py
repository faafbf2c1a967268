"""matplotlib set up offscreen (Agg: no display on the cell PC or in CI) and a figure → PNG bytes.

The pictures and plots take ``plt`` from here, so that the backend is chosen before pyplot is first imported.
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

DPI = 100


def png(fig: Figure) -> bytes:
    """``fig`` as a PNG (white background, trimmed to its content); the figure is closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, facecolor="white", bbox_inches="tight", pad_inches=0.08)
    plt.close(fig)
    return buf.getvalue()
