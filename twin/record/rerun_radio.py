"""Radio: bearings in the local view, each sweep as a plot of RSSI against servo angle,
detections and comm links.

    local/bearings/{r}               LineStrips2D  per good bearing: rays z and z+pi, the
                                                   used one wide in the tag's colour (history)
    local/robots/{r}/measurements    Points2D      per bearing attempt: tag colour, red if
                                                   it failed (history)
    local/detections/{r}             Points2D      per detection, tag colour (history)
    local/comms/{a}-{b}              LineStrips2D  while the link is up, empty when down
    sweep/{r}/samples                Points2D      per sweep: (servo deg, RSSI dBm) heard
    sweep/{r}/fit                    LineStrips2D  per sweep: the cos 2theta least-squares fit
    sweep/{r}/candidates             LineStrips2D  per bearing: servo angles of z and z+pi,
                                                   the used one wide (labels "z", "z+pi")
    sweep/{r}/peak                   Points2D      per bearing: the fit at the chosen angle

The sweep's fit is for the eye (the first harmonic of 2 theta, the loop's figure-eight);
the bearing itself is the controller's (``twin.bearing.fit_bearing``) and its candidates
are drawn where it put them.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

import rerun as rr

from . import rerun_colors as colors
from .rerun_canvas import Track, same_angle, ui
from .rerun_names import LOCAL, bearings, detections, label, part, robot, sweep

FIT_STEP_DEG = 2.0
LINK_STEP_M = 5.0  # a link line is redrawn when an end moved this far


def harmonic_fit(servo_deg: np.ndarray, rssi_dbm: np.ndarray):
    """Least-squares ``r = c0 + c1 cos 2s + c2 sin 2s`` (s servo angle); coefficients or
    None with fewer than 4 samples."""
    if len(servo_deg) < 4:
        return None
    s = np.radians(servo_deg)
    design = np.stack([np.ones_like(s), np.cos(2 * s), np.sin(2 * s)], axis=1)
    return np.linalg.lstsq(design, rssi_dbm, rcond=None)[0]


def harmonic(coef, servo_deg):
    s = np.radians(np.asarray(servo_deg, dtype=float))
    return coef[0] + coef[1] * np.cos(2 * s) + coef[2] * np.sin(2 * s)


class Radio:
    def __init__(self, canvas, ray_length_m: float = 150.0) -> None:
        self.canvas, self.scene = canvas, canvas.scene
        self.ray_length_m = ray_length_m
        self._sweeps: dict = defaultdict(list)  # (robot, sweep_id) -> [(servo deg, rssi, world - servo rad)]
        self._links: dict[tuple[str, str], bool] = {}
        self._moved: dict[str, Track] = {}

    def on_run_start(self, r: dict, t: float, wall) -> None:
        c = self.canvas
        for info in r.get("robots", []):
            name = info["name"]
            c.style(robot(name, "measurements"), rr.Points2D.from_fields(radii=[ui(3.5)]))
            c.style(detections(name), rr.Points2D.from_fields(radii=[ui(2.5)], show_labels=False))
            c.style(sweep(name, "samples"), rr.Points2D.from_fields(radii=[ui(3.0)]))
            c.style(sweep(name, "fit"), rr.LineStrips2D.from_fields(radii=[ui(1.0)]))
            c.style(sweep(name, "peak"), rr.Points2D.from_fields(radii=[ui(5.0)]))

    # -- sweeps ----------------------------------------------------------------------
    def on_sample(self, r: dict, t: float, wall) -> None:
        servo = float(r["servo_rad"])
        offset = float(r.get("bearing_world_rad", servo)) - servo
        self._sweeps[(r["robot"], r.get("sweep_id"))].append((math.degrees(servo), r.get("rssi_dbm"), offset))

    def _draw_sweep(self, key, bearing: dict | None, t: float, wall) -> None:
        samples = self._sweeps.pop(key, [])
        heard = np.array([(s, q) for s, q, _ in samples if q is not None], dtype=float).reshape(-1, 2)
        if not len(heard):
            return
        name, c = key[0], self.canvas
        color = self.scene.tag_color.get(bearing.get("tag"), colors.OTHER_RAY) if bearing else colors.OTHER_RAY
        c.col(sweep(name, "samples"), rr.Points2D).row(t, wall, positions=heard.tolist(), colors=[color])
        smin, smax = min(s for s, _, _ in samples), max(s for s, _, _ in samples)
        coef = harmonic_fit(heard[:, 0], heard[:, 1])
        if coef is not None:
            grid = np.append(np.arange(smin, smax, FIT_STEP_DEG), smax)
            c.col(sweep(name, "fit"), rr.LineStrips2D).row(
                t, wall, strips=[np.stack([grid, harmonic(coef, grid)], -1)], colors=[color])
        if bearing is None or not bearing.get("ok"):
            c.col(sweep(name, "candidates"), rr.LineStrips2D).row(t, wall, strips=[])
            c.col(sweep(name, "peak"), rr.Points2D).row(t, wall, positions=[])
            return
        lo, hi = float(heard[:, 1].min()) - 8.0, float(heard[:, 1].max()) + 3.0  # labels (mid-line) below the peak
        offset = samples[0][2]
        used = bearing.get("used_rad")
        strips, cols, radii, labels, chosen = [], [], [], [], None
        for ang, text in ((bearing.get("z_rad"), "z"), (bearing.get("z_twin_rad"), "z+pi")):
            if ang is None:
                continue
            s = smin + (math.degrees(float(ang) - offset) - smin) % 360.0  # servo angle of that world bearing
            if s > smax + 1e-6:
                continue
            picked = same_angle(ang, used) or (used is None and text == "z")
            strips.append(((s, lo), (s, hi)))
            cols.append(color if picked else colors.OTHER_RAY)
            radii.append(ui(2.0 if picked else 0.75))
            labels.append(text)
            if picked:
                chosen = s
        c.col(sweep(name, "candidates"), rr.LineStrips2D).row(t, wall, strips=strips, colors=cols, radii=radii,
                                                              labels=labels)
        if chosen is not None and coef is not None:
            c.col(sweep(name, "peak"), rr.Points2D).row(
                t, wall, positions=[(chosen, float(harmonic(coef, chosen)))], colors=[color],
                labels=[label(f"{bearing.get('tag')} {chosen:.0f} deg")])
        else:
            c.col(sweep(name, "peak"), rr.Points2D).row(t, wall, positions=[])

    def close(self) -> None:
        for key in list(self._sweeps):  # sweeps cut short by the end of the run
            self._draw_sweep(key, None, self.scene.last_t, self.scene.last_wall)

    # -- bearings, detections ----------------------------------------------------------
    def on_bearing(self, r: dict, t: float, wall) -> None:
        name, c = r["robot"], self.canvas
        self._draw_sweep((name, r.get("sweep_id")), r, t, wall)
        xy = [float(v) for v in r["sensor_xy_m"]]
        ok = bool(r.get("ok"))
        tag_color = self.scene.tag_color.get(r.get("tag"), colors.OTHER_RAY)
        c.col(robot(name, "measurements"), rr.Points2D).row(t, wall, positions=[xy],
                                                            colors=[tag_color if ok else colors.FAILED])
        if not ok:
            return
        used = r.get("used_rad")
        strips, cols, radii = [], [], []
        for ang in (float(r["z_rad"]), float(r["z_twin_rad"])):
            end = (xy[0] + self.ray_length_m * math.cos(ang), xy[1] + self.ray_length_m * math.sin(ang))
            strips.append((tuple(xy), end))
            wide = same_angle(ang, used)
            cols.append(tag_color if wide or used is None else colors.OTHER_RAY)
            radii.append(ui(2.0 if wide else 0.75))
        c.col(bearings(name), rr.LineStrips2D).row(t, wall, strips=strips, colors=cols, radii=radii)

    def on_detection(self, r: dict, t: float, wall) -> None:
        name = r["robot"]
        xy = r.get("xy_m") or self.scene.est.get(name)
        if xy is not None:
            tag = r.get("tag")
            self.canvas.col(detections(name), rr.Points2D).row(
                t, wall, positions=[[float(v) for v in xy]], labels=[label(tag)],
                colors=[self.scene.tag_color.get(tag, colors.OTHER_RAY)])

    # -- comm links ------------------------------------------------------------------
    def _draw_link(self, t: float, wall, a: str, b: str) -> None:
        xy_a, xy_b = self.scene.where(a), self.scene.where(b)
        if xy_a is not None and xy_b is not None:
            self.canvas.col(self._link_path(a, b), rr.LineStrips2D).row(t, wall, strips=[(tuple(xy_a), tuple(xy_b))])

    def _link_path(self, a: str, b: str) -> str:
        path = f"{LOCAL}/comms/{part(a)}-{part(b)}"
        if not self.canvas.has(path):
            self.canvas.style(path, rr.LineStrips2D.from_fields(colors=[colors.LINK], radii=[ui(0.5)]))
        return path

    def on_link(self, r: dict, t: float, wall) -> None:
        a, b, up = str(r["a"]), str(r["b"]), bool(r["up"])
        self._links[(a, b)] = up
        if up:
            self._draw_link(t, wall, a, b)
        else:
            self.canvas.col(self._link_path(a, b), rr.LineStrips2D).row(t, wall, strips=[])

    def on_pose(self, r: dict, t: float, wall) -> None:
        name = r["robot"]
        moved = self._moved.setdefault(name, Track(LINK_STEP_M))
        if moved.step(r["est_xy_m"]) is None and moved.last != tuple(map(float, r["est_xy_m"])):
            return
        for (a, b), up in self._links.items():
            if up and name in (a, b):
                self._draw_link(t, wall, a, b)
