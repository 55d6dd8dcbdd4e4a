"""Metric points of the result classes (a mixin used by simulate and spectral results)."""

from __future__ import annotations


class PointMetrics:
    """Mixin of the result classes: metric points and the JSON summary.

    Needs ``metrics``, ``corners``, ``mean(name)`` and ``sem(name)``. Per-corner metrics have
    one point per corner; ``awz_m_s2`` has the CoG first (full car) then the corners.
    """

    @property
    def awz_points(self) -> tuple[str, ...]:
        """Points where a_wz (m/s^2) is given: the CoG then each corner (quarter car: "Q")."""
        return ("CoG",) + self.corners if len(self.corners) > 1 else self.corners

    def points(self, name: str) -> tuple[str, ...]:
        """The point labels of metric ``name`` (``awz_points`` for a_wz, else the corners)."""
        return self.awz_points if name == "awz_m_s2" else self.corners

    def summary(self) -> dict:
        """``{metric: {point: {"mean": m, "sem": s}}}``, JSON-ready."""
        out = {}
        for name in self.metrics:
            mu, se = self.mean(name), self.sem(name)
            out[name] = {p: {"mean": float(mu[i]), "sem": float(se[i])} for i, p in enumerate(self.points(name))}
        return out
