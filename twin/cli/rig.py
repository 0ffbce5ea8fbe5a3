"""``twin rig provision-signing RIG.yaml [--robot NAME]``: put each vehicle's MAVLink 2
signing key (from the rig) on its autopilot, only while it is disarmed
(``hardware.signing``)."""

from __future__ import annotations

from .common import CliError, guarded


def register(sub) -> None:
    p = sub.add_parser("rig", help="set up the devices of a rig file")
    rsub = p.add_subparsers(dest="rig_command", metavar="ACTION", required=True)
    ps = rsub.add_parser("provision-signing",
                         help="put the rig's MAVLink signing key on each autopilot (disarmed only)")
    ps.add_argument("rig", metavar="RIG.yaml")
    ps.add_argument("--robot", metavar="NAME", default=None, help="only this robot (default: every robot)")
    ps.add_argument("--timeout", type=float, default=15.0, metavar="S",
                    help="seconds to wait for each autopilot (default 15)")
    ps.set_defaults(func=provision_signing)


@guarded
def provision_signing(args) -> int:
    from hardware.rig import RigError, load_rig
    from hardware.signing import ProvisionError, ensure_key_file, provision

    try:
        rig = load_rig(args.rig)
    except RigError as exc:
        raise CliError(exc.one_line()) from None
    robots = [r for r in rig.robots if args.robot in (None, r.name)]
    if not robots:
        raise CliError(f"{args.rig}: no robot {args.robot!r} in this rig")
    for i, r in enumerate(robots):
        where = f"{args.rig}: robots[{rig.robots.index(r)}].vehicle"
        try:
            key = ensure_key_file(r.vehicle, rig.base_dir)
            print(f"{r.name}: {provision(r.vehicle, key, args.timeout)}")
        except (ProvisionError, ValueError, OSError) as exc:
            raise CliError(f"{where}: {exc}") from None
    return 0
