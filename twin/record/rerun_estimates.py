"""Tags in the local view: where they truly are (simulation) and where the estimators put
them, with 1-sigma ellipses.

    local/tags/{t}/truth             Points2D      at the start; a moving tag also per
                                                   motion step (``tag`` records)
    local/tags/{t}/truth/track       LineStrips2D  a moving tag: one segment per motion step
                                                   (history)
    local/tags/{t}/estimate          Points2D      per estimate (label "{t} est", on hover)
    local/tags/{t}/estimate/ellipse  LineStrips2D  per estimate, 1-sigma outline
"""

from __future__ import annotations

import numpy as np

import rerun as rr

from .rerun_canvas import ui
from .rerun_names import label, tag

ELLIPSE_POINTS = 48


def ellipse_outline(mean_xy, cov, n: int = ELLIPSE_POINTS, k_sigma: float = 1.0) -> np.ndarray:
    """Closed (n+1, 2) outline of the ``k_sigma`` ellipse of a 2x2 covariance, rotated
    along its eigenvectors (``Ellipses2D`` has no rotation)."""
    w, v = np.linalg.eigh(np.asarray(cov, dtype=float))
    a = np.linspace(0.0, 2 * np.pi, n + 1)
    a[-1] = 0.0
    unit = np.stack([np.cos(a), np.sin(a)], -1) * (k_sigma * np.sqrt(np.clip(w, 0.0, None)))
    return np.asarray(mean_xy, dtype=float) + unit @ v.T


class Estimates:
    def __init__(self, canvas) -> None:
        self.canvas, self.scene = canvas, canvas.scene
        self._last_truth: dict[str, tuple[float, float]] = {}

    def on_run_start(self, r: dict, t: float, wall) -> None:
        c = self.canvas
        for info in r.get("tags", []):
            name = info["name"]
            color = self.scene.tag_color[name]
            if info.get("true_xy_m") is not None:
                xy = tuple(float(v) for v in info["true_xy_m"])
                self._last_truth[name] = xy
                # positions on the timeline (a static position would hide a moving tag's steps)
                c.style(tag(name), rr.Points2D.from_fields(colors=[color], labels=[label(name)], radii=[ui(3.0)]))
                c.col(tag(name), rr.Points2D).row(t, wall, positions=[xy])
            c.style(tag(name, "truth/track"), rr.LineStrips2D.from_fields(colors=[color], radii=[ui(0.75)]))
            c.style(tag(name, "estimate"), rr.Points2D.from_fields(colors=[color], radii=[ui(4.5)],
                                                                   labels=[label(f"{name} est")], show_labels=False))
            c.style(tag(name, "estimate/ellipse"), rr.LineStrips2D.from_fields(colors=[color], radii=[ui(1.0)]))

    def on_tag(self, r: dict, t: float, wall) -> None:
        """A moving tag's true position at one motion step."""
        name = r["tag"]
        xy = (float(r["true_xy_m"][0]), float(r["true_xy_m"][1]))
        self.canvas.col(tag(name), rr.Points2D).row(t, wall, positions=[xy])
        last = self._last_truth.get(name)
        if last is not None:
            self.canvas.col(tag(name, "truth/track"), rr.LineStrips2D).row(t, wall, strips=[(last, xy)])
        self._last_truth[name] = xy

    def on_estimate(self, r: dict, t: float, wall) -> None:
        name = r["tag"]
        mean = [float(v) for v in r["mean_xy_m"]]
        self.canvas.col(tag(name, "estimate"), rr.Points2D).row(t, wall, positions=[mean])
        self.canvas.col(tag(name, "estimate/ellipse"), rr.LineStrips2D).row(
            t, wall, strips=[ellipse_outline(mean, r["cov_m2"])])
