"""What the figures share: a new Axes where none is given, colours, and the buoy's two panels."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from replicate import paper

#: Colours of the rewards, in their order of appearance, and line styles of the batteries.
REWARD_COLOURS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3", "#8c8c8c")
CAPACITY_STYLES = ("-", "--", ":", "-.")


def axes_or_new(ax, figsize, nrows: int = 1, ncols: int = 1, **subplots):
    """``ax``, or the Axes of a new figure of ``figsize`` (inches), ``nrows`` x ``ncols`` panels
    (``plt.subplots``' array of them, with its keywords ``subplots``)."""
    if ax is None:
        _, ax = plt.subplots(nrows, ncols, figsize=figsize, constrained_layout=True, **subplots)
    return ax


def ci_err(value, low, high) -> np.ndarray:
    """Error-bar lengths below and above ``value`` of the interval [low, high], shape (2, n)."""
    return np.reshape([np.subtract(value, low), np.subtract(high, value)], (2, -1))


def reward_colours(rewards, palette=REWARD_COLOURS) -> dict:
    """Reward -> colour, the palette's colours in the rewards' order (cycled)."""
    return {r: palette[i % len(palette)] for i, r in enumerate(rewards)}


def quantile_bands(ax, day, band, name: str, colour, alphas=(0.15, 0.3), labels=(None, None)) -> None:
    """The 5-95 % and 25-75 % bands over runs of ``band``'s ``{name}_qNN`` columns."""
    for (low, high), alpha, label in zip((("q05", "q95"), ("q25", "q75")), alphas, labels):
        ax.fill_between(
            day, band[f"{name}_{low}"], band[f"{name}_{high}"], color=colour, alpha=alpha, lw=0, label=label
        )


def style_battery_frequency_axes(top, bottom, fs_label: str, xlabel: str, title: str) -> None:
    """Labels and limits shared by the buoy's two-panel figures (battery over Fs)."""
    for level in paper.R6_BANDS:
        top.axhline(level, color="0.5", lw=0.6, ls=":")
    top.set_ylabel("battery level B")
    top.set_ylim(0, 1.02)
    bottom.set_ylabel(fs_label)
    bottom.set_ylim(0, 1.1)
    bottom.set_xlabel(xlabel)
    top.set_title(title)
