"""The lab's one way to finish a figure: the command that made it as a small title, then PNG."""
from __future__ import annotations

import os


def save_figure(fig, path, command: str, *, dpi: int = 120) -> str:
    """Write ``fig`` to ``path`` (PNG; parent folders created) under ``command`` and close it."""
    import matplotlib.pyplot as plt

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.suptitle(command, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return str(path)
