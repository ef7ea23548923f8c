"""Where a figure goes and how it is named: file names, the paper's figure numbers,
formats, and :class:`_Style` (folder, format, resolution, titles)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never needs a display
import matplotlib.pyplot as plt  # noqa: E402

#: File names of the figures (without the format's extension in ``write_figures``).
FIGURES = {
    "d": "fig2_d.png",
    "theta": "fig3_theta.png",
    "beta": "fig4_beta.png",
    "v1_error": "fig4b_v1_error.png",
    "bhat": "fig5_bhat.png",
    "chat": "fig6_chat.png",
    "xy": "fig7_xy.png",
    "torques": "torques.png",
}
#: The paper's figure number of each figure (used in titles of the paper scenario only).
PAPER_NUMBERS = {"d": "Fig. 2", "theta": "Fig. 3", "beta": "Fig. 4", "v1_error": "Fig. 4",
                 "bhat": "Fig. 5", "chat": "Fig. 6", "xy": "Fig. 7"}
DPI = 150
FORMATS = ("png", "pdf", "svg")
# The samples drawn above the mean, thin and dark: where they chatter they are the
# figure's point, where they do not they lie on the mean and still show.
_SAMPLE = dict(color="0.15", lw=0.5, zorder=3)
_AVERAGE = dict(color="C0", lw=2.2, alpha=0.55, zorder=2)


class _Style:
    """Where a figure goes: folder, format, resolution, the scenario's name."""

    def __init__(self, out: Path, fmt: str, dpi: int, scenario: str):
        if fmt not in FORMATS:
            raise ValueError(f"fmt={fmt!r}: must be one of {', '.join(FORMATS)}")
        self.out, self.fmt, self.dpi, self.scenario = out, fmt, int(dpi), scenario

    def title(self, key: str, what: str) -> str:
        if self.scenario == "paper":
            number = f"{PAPER_NUMBERS[key]} " if key in PAPER_NUMBERS else ""
            return f"{number}(Section V): {what}" if number else f"Section V: {what}"
        return f"{self.scenario}: {what}" if self.scenario else what

    def save(self, fig, key: str) -> Path:
        file = self.out / Path(FIGURES[key]).with_suffix(f".{self.fmt}").name
        fig.savefig(file, dpi=self.dpi, bbox_inches="tight")  # panels beside the axes
        plt.close(fig)
        return file
