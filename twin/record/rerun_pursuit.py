"""A Rerun recording of a pursuit-evasion game (``twin.pursuit``), to watch it turn by turn.

Timeline ``turn`` (sequence). Entities, coordinates in steps about the arena's centre:

    game/arena            the arena's wall (static; lion and man only)
    game/pursuer          the pursuer at the start of each turn (and its track so far)
    game/evader           the evader, likewise
    game/bearing          the measured bearing b(t) from the pursuer (white) and the cone
                          b +- alpha the evader may be in (grey)
    game/true_bearing     b*(t), the line to the evader (magenta)
    game/covered          the outline of the covered region Omega(p) (Definition 3, lion
                          and man with the 11.1.2 pursuer)
    plots/separation      |p(t) - e(t)|
    log/result            the winner and the number of turns (static)
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

from ..pursuit.game import Game, unit
from . import rerun_colors as colors
from .rerun_names import APPLICATION_ID
from .rerun_recorder import recording_id_for

TURN = "turn"
PURSUER, EVADER = (255, 80, 40), colors.robot_color(1)


def covered_outline(p, r: float, reach: float, n: int = 48) -> list[tuple[float, float]]:
    """Outline of Omega(p): the far half of the capture circle and the cone's rays out to
    radius ``reach`` about the centre, joined by an arc of that radius."""
    p = np.asarray(p, float)
    P = float(np.hypot(*p))
    a = math.atan2(p[1], p[0])
    th = math.atan2(r, P)
    half = [p + r * unit(a + s) for s in np.linspace(math.pi / 2, -math.pi / 2, n)]  # u -> far side -> v
    far = max(reach, math.hypot(P, r))
    arc = [far * unit(a + s) for s in np.linspace(-th, th, n)]
    return [tuple(map(float, x)) for x in half + arc + [half[0]]]


def record_game(game: Game, path, title: str, covered: bool = False, ray: float | None = None) -> None:
    """Write ``game`` to the ``.rrd`` file ``path`` (deterministic recording id from
    ``title``). ``covered``: draw Omega(p) each turn; ``ray``: length of the bearing lines
    (default: the separation)."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id_for("pursuit", title))
    rec.save(str(path))
    R = game.arena_radius
    if math.isfinite(R):
        circle = [tuple(map(float, R * unit(s))) for s in np.linspace(0, 2 * math.pi, 181)]
        rec.log("game/arena", rr.LineStrips2D([circle], colors=[colors.LAKE]), static=True)
    rec.log("log/result", rr.TextLog(f"{title}: {game.winner} wins after {game.turns} turns "
                                     f"(alpha {math.degrees(game.alpha):.2f} deg, capture radius "
                                     f"{game.capture_radius:g}, arena {R:g})"), static=True)
    sep = game.separation
    for k in range(len(game.pursuer)):
        rec.set_time(TURN, sequence=k)
        p, e = game.pursuer[k], game.evader[k]
        rec.log("game/pursuer", rr.Points2D([p], colors=[PURSUER], radii=[max(game.capture_radius, 0.3)],
                                           labels=["pursuer"]))
        rec.log("game/evader", rr.Points2D([e], colors=[EVADER], radii=[0.3], labels=["evader"]))
        rec.log("game/pursuer/track", rr.LineStrips2D([game.pursuer[: k + 1]], colors=[PURSUER]))
        rec.log("game/evader/track", rr.LineStrips2D([game.evader[: k + 1]], colors=[EVADER]))
        rec.log("plots/separation", rr.Scalars(float(sep[k])))
        if k < len(game.bearing):
            b, length = float(game.bearing[k]), ray or float(sep[k]) * 1.2
            tip = lambda ang: tuple(map(float, p + length * unit(ang)))  # noqa: E731
            rec.log("game/bearing", rr.LineStrips2D(
                [[tuple(p), tip(b)], [tuple(p), tip(b - game.alpha)], [tuple(p), tip(b + game.alpha)]],
                colors=[colors.BASE, colors.OTHER_RAY, colors.OTHER_RAY]))
            rec.log("game/true_bearing", rr.LineStrips2D([[tuple(p), tuple(map(float, e))]], colors=[colors.GPS_ERROR]))
            if covered and float(np.hypot(*p)) > 1e-9:
                rec.log("game/covered", rr.LineStrips2D([covered_outline(p, game.capture_radius, R)],
                                                         colors=[colors.LOCAL_SEARCH]))
    rec.flush()
    rec.disconnect()
