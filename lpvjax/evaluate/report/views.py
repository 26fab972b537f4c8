"""The two views an FDI engineer looks for first: one faulty flight over time, and the design at a glance.

:func:`engineer_views` draws both (:mod:`.flight`, :mod:`.design_figure`) for the report's reference loop
(:func:`.flight.reference_variant`); :meth:`EngineerViews.insert` puts them into report.md: the figures at the
top of "Figures" (with the line saying why the flight is left out, when it is) and the section "The design"
after "Thresholds".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from .design_figure import design_figure, design_lines
from .flight import Flight, flight_figure, reference_variant

__all__ = ["EngineerViews", "engineer_views"]


@dataclasses.dataclass
class EngineerViews:
    """The views' figures (caption, path; the flight first), the section "The design" and the flight's note."""

    figures: list[tuple[str, str]]
    design_section: list[str]
    flight_note: str = ""
    flight: Flight | None = None

    def insert(self, text: str) -> str:
        """report.md ``text`` with the section "The design" after "Thresholds" (else before "Figures", else at
        the end) and the flight's note at the top of "Figures"."""
        if self.design_section:
            block = "\n".join(self.design_section).rstrip("\n") + "\n\n"
            at = text.find("\n## Thresholds\n")
            nxt = text.find("\n## ", at + 1) if at >= 0 else text.find("\n## Figures\n")
            text = text + "\n" + block if nxt < 0 else text[: nxt + 1] + block + text[nxt + 1 :]
        if self.flight_note:
            head = "\n## Figures\n"
            at = text.find(head)
            note = f"\n{self.flight_note}\n"
            text = text + note if at < 0 else text[: at + len(head)] + note + text[at + len(head) :]
        return text


def engineer_views(
    run: Any, sensors: Sequence[str], mdf: pd.DataFrame, figdir: Path, files: list[Path]
) -> EngineerViews:
    """Draw the representative flight (``figures/flight.png``, a sweep of the simulator only) and the design
    (``figures/design.png``) into ``figdir`` (appended to ``files``)."""
    variant = reference_variant(run.metrics)
    figs, note, flight = flight_figure(run, list(sensors), figdir, files)
    dfigs, glance, meas = design_figure(run, variant, mdf, figdir, files)
    name = str(variant["design"]) if variant else (next(iter(run.designs), None) if run.designs else None)
    return EngineerViews(figs + dfigs, design_lines(name, glance, meas), note, flight)
