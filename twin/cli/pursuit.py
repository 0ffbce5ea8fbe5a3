"""``twin pursuit open-plane|lion-man [options] [--rerun FILE.rrd]``: play one game of
thesis chapters 10/11 (``twin.pursuit``), print its outcome, optionally record it."""

from __future__ import annotations

import math

from .common import CliError, guarded

EVADERS = ("three-phase", "flee", "random")


def register(sub) -> None:
    p = sub.add_parser("pursuit", help="play one pursuit-evasion game (thesis 10/11) and optionally record it")
    p.add_argument("game", choices=("open-plane", "lion-man"))
    p.add_argument("--alpha-deg", type=float, default=30.0, help="largest bearing offset (deg, default 30)")
    p.add_argument("--policy", default=None,
                   help="pursuer: bearing, smoothed, drift-corrected (open plane default bearing), "
                        "covering (lion and man default, the 11.1.2 pursuer)")
    p.add_argument("--evader", default="three-phase", choices=EVADERS, help="lion and man evader (default three-phase)")
    p.add_argument("--arena-radius", type=float, default=None,
                   help="lion and man arena radius in steps (default r / tan(alpha), Theorem 11.3)")
    p.add_argument("--capture-radius", type=float, default=math.sqrt(2), help="in steps (default sqrt(2))")
    p.add_argument("--turns", type=int, default=500, help="horizon (default 500)")
    p.add_argument("--seed", type=int, default=0, help="random evader's seed (default 0)")
    p.add_argument("--rerun", metavar="FILE.rrd", default=None, help="write a Rerun recording of the game")
    p.set_defaults(func=run)


@guarded
def run(args) -> int:
    from ..pursuit import lion_man, open_plane, pursuers, theory
    from ..pursuit.game import play
    from ..rng import stream

    alpha = math.radians(args.alpha_deg)
    if args.turns < 1:
        raise CliError("twin pursuit: --turns must be >= 1")
    top = math.pi / 2 if args.game == "open-plane" or (args.policy not in (None, "covering")) else math.pi / 4
    if not 0 < alpha <= top + 1e-12:
        raise CliError(f"twin pursuit: --alpha-deg must be in (0, {math.degrees(top):g}]")
    if args.game == "open-plane":
        policy = args.policy or "bearing"
        if policy not in pursuers.POLICY_NAMES:
            raise CliError(f"twin pursuit: --policy must be one of {', '.join(pursuers.POLICY_NAMES)} in the open plane")
        ev = open_plane.RoundEvader(alpha)
        g = play(pursuers.make_policy(policy, alpha), ev, args.turns, alpha, evader_start=(2.0, 0.0))
        sep, gamma = g.separation, theory.corollary_rate(alpha)
        print(f"open plane, alpha {args.alpha_deg:g} deg, {policy} pursuer, {g.turns} turns: separation "
              f"{sep[0]:.2f} -> {sep[-1]:.2f} steps ({(sep[-1] - sep[0]) / g.turns:.4f} per turn; "
              f"Corollary 1: {gamma:.4f}), {len(ev.round_starts)} rounds")
        title = f"open-plane/{policy}/{args.alpha_deg:g}"
    else:
        r = args.capture_radius
        if r < math.sqrt(2) - 1e-12 and args.policy in (None, "covering"):
            raise CliError("twin pursuit: --capture-radius must be >= sqrt(2) steps for the covering pursuer (Lemma 11.3)")
        R = args.arena_radius if args.arena_radius is not None else theory.pursuer_win_radius(min(alpha, math.pi / 4), r)
        if R <= 0:
            raise CliError("twin pursuit: --arena-radius must be > 0")
        policy = args.policy or "covering"
        if policy == "covering":
            pursuer = None
        elif policy in pursuers.POLICY_NAMES:
            pursuer = pursuers.make_policy(policy, alpha, R)
        else:
            raise CliError(f"twin pursuit: --policy must be covering or one of {', '.join(pursuers.POLICY_NAMES)}")
        ev = {"three-phase": lambda: lion_man.ThreePhaseEvader(alpha, r, R),
              "flee": lambda: lion_man.FleeingEvader(alpha, 1.0),
              "random": lambda: lion_man.RandomEvader(alpha, stream(args.seed, "pursuit-cli"))}[args.evader]()
        g = lion_man.play_lion_man(R, alpha, r, ev, args.turns, pursuer=pursuer)
        print(f"lion and man, alpha {args.alpha_deg:g} deg, arena {R:.2f}, capture radius {r:.3g}, {policy} pursuer "
              f"vs {args.evader} evader: {g.winner} wins after {g.turns} turns (r/tan(alpha) = "
              f"{r / math.tan(alpha):.2f}; Theorem 11.1 radius {theory.evader_win_radius(alpha, r):.4g})")
        title = f"lion-man/{policy}/{args.evader}/{args.alpha_deg:g}/{R:g}"
    if args.rerun:
        from ..record.rerun_pursuit import record_game

        record_game(g, args.rerun, title, covered=args.game == "lion-man" and policy == "covering")
        print(f"wrote {args.rerun}")
    return 0
