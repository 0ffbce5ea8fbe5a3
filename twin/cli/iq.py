"""``twin iq``: tag pulses in SDR recordings, and the recordings the twin's SDR would make.

    twin iq detect REC.sigmf-meta [--frequency-mhz F ...] [--json OUT] [--threshold-db 6]
                   [--pulse-width-s 0.02] [--bandwidth-khz 5] [--calibration-db DB] [--ppm P]
                   [--center-mhz F]
    twin iq synth SCENARIO --robot NAME --duration-s T --out REC [--start-s 0] [--servo-deg 0]
                  [--sweep] [--sample-rate-hz 2.4e6] [--center-mhz F] [--gain-db 30] [--ppm 0]
                  [--bits N] [--datatype ci16_le|cf32_le] [--cw-mhz F --cw-dbm P]
"""

from __future__ import annotations

import argparse
import math
import sys

from .common import CliError, add_scenario_args, guarded, load_from_args, write_json_atomic


def register(subparsers) -> None:
    p = subparsers.add_parser("iq", help="tag pulses from SDR samples (SigMF): detect, synthesize",
                              description="Tag pulses in SigMF recordings of an SDR, and the recordings the twin's SDR would make.")
    sub = p.add_subparsers(dest="iq_command", metavar="ACTION")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    d = sub.add_parser("detect", help="detect tag pulses in a SigMF recording",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                       description="Channelize the recording to each tag frequency and detect its pulses "
                                   "(twin.sdr.detector); prints a table per frequency.")
    d.add_argument("recording", help="REC.sigmf-meta (or its .sigmf-data, or the base name)")
    d.add_argument("--frequency-mhz", type=float, action="append", default=[], metavar="F",
                   help="a tag frequency (repeatable; default: the recording's tag annotations)")
    d.add_argument("--json", metavar="OUT", help="write the pulses as JSON")
    d.add_argument("--threshold-db", type=float, default=6.0, help="detection: pulse level over the floor, dB")
    d.add_argument("--pulse-width-s", type=float, default=0.02, help="the tags' pulse width, s")
    d.add_argument("--bandwidth-khz", type=float, default=5.0, help="channel width around each tag, kHz")
    d.add_argument("--calibration-db", type=float, default=None,
                   help="dBm = dBFS + this (default: the recording's twin:calibration_db, else 0: levels in dBFS)")
    d.add_argument("--ppm", type=float, default=0.0, help="the SDR's oscillator error, ppm")
    d.add_argument("--center-mhz", type=float, default=None, help="the tuning, when the recording lacks it")
    d.set_defaults(func=guarded(run_detect))

    s = sub.add_parser("synth", help="write what a robot's SDR would record (SigMF)",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                       description="Synthesize the IQ samples of a robot's SDR standing at its start, the antenna at "
                                   "a fixed servo angle or (--sweep) turning as in a bearing: the scenario's tags, "
                                   "propagation, loop gain and receiver noise. The true pulses, the tag list and "
                                   "(--sweep) every dwell's servo angle go in the annotations.")
    add_scenario_args(s, optional=False)
    s.add_argument("--robot", required=True, help="the robot whose SDR records")
    s.add_argument("--duration-s", type=float, required=True, help="length of the recording, s")
    s.add_argument("--out", required=True, metavar="REC", help="REC.sigmf-meta and REC.sigmf-data are written")
    s.add_argument("--start-s", type=float, default=0.0, help="mission time of the first sample, s")
    s.add_argument("--servo-deg", type=float, default=0.0,
                   help="antenna angle from the bow, deg (with --sweep: where the servo starts)")
    s.add_argument("--sweep", action="store_true",
                   help="turn the antenna as in a bearing, sweep after sweep (the robot's servo step, speed, "
                        "limits and dwell); `twin iq detect` then fits a bearing per sweep")
    s.add_argument("--sample-rate-hz", type=float, default=2.4e6)
    s.add_argument("--center-mhz", type=float, default=None, help="the tuning (default: the middle of the tags)")
    s.add_argument("--gain-db", type=float, default=30.0, help="SDR gain (0 dBFS = -30 dBm - gain)")
    s.add_argument("--ppm", type=float, default=0.0, help="the SDR's oscillator error, ppm")
    s.add_argument("--bits", type=int, default=None, help="ADC bits (default: no quantisation, clipping only)")
    s.add_argument("--datatype", choices=("ci16_le", "cf32_le"), default="ci16_le")
    s.add_argument("--cw-mhz", type=float, default=None, help="add a CW interferer on this frequency")
    s.add_argument("--cw-dbm", type=float, default=-100.0, help="its power at the antenna port, dBm")
    s.set_defaults(func=guarded(run_synth))


def _positive(name: str, value: float) -> None:
    if not (value > 0 and math.isfinite(value)):
        raise CliError(f"{name}: must be a positive number, not {value:g}")


def run_detect(args) -> int:
    from twin.sdr.detector import DetectorConfig, PulseDetector, detect_chunks
    from twin.sdr.sigmf_io import RecordingError, open_recording

    for name in ("pulse_width_s", "bandwidth_khz"):
        _positive("--" + name.replace("_", "-"), getattr(args, name))
    try:
        rec = open_recording(args.recording, args.center_mhz)
    except RecordingError as exc:
        raise CliError(str(exc)) from None
    freqs = args.frequency_mhz or rec.tag_frequencies_mhz()
    if not freqs:
        raise CliError(f"{rec.path}: no --frequency-mhz given and no tag annotations in the recording")
    cal = args.calibration_db if args.calibration_db is not None else (rec.calibration_db or 0.0)
    units = "dBm" if (args.calibration_db is not None or rec.calibration_db is not None) else "dBFS"
    try:
        cfg = DetectorConfig(bandwidth_khz=args.bandwidth_khz, pulse_width_s=args.pulse_width_s,
                             threshold_db=args.threshold_db, calibration_db=cal, ppm=args.ppm)
        det = PulseDetector(rec.sample_rate_hz, rec.center_mhz, freqs, cfg)
    except ValueError as exc:
        raise CliError(f"{rec.path}: {exc}") from None
    pulses = detect_chunks(rec.read, rec.sample_count, det)
    duration = rec.sample_count / rec.sample_rate_hz
    print(f"{rec.path}: {duration:.2f} s at {rec.sample_rate_hz / 1e6:g} MS/s, tuned to {rec.center_mhz:.6f} MHz "
          f"({rec.datatype}), levels in {units}")
    for f in freqs:
        mine = [p for p in pulses if p.frequency_mhz == f]
        rate = len(mine) / duration * 60.0 if duration > 0 else 0.0
        print(f"\n{f:.6f} MHz: {len(mine)} pulses ({rate:.1f} per minute)")
        if mine:
            print(f"  {'t_s':>10} {'peak_db':>8} {'mean_db':>8} {'noise_db':>8} {'snr_db':>7} {'width_ms':>8}")
            for p in mine:
                print(f"  {p.t_s:10.4f} {p.peak_db:8.1f} {p.mean_db:8.1f} {p.noise_db:8.1f} {p.snr_db:7.1f} "
                      f"{p.width_s * 1e3:8.1f}")
    bearings = _sweep_bearings(rec.annotated("dwell"), pulses, freqs)
    if bearings:
        print("\nbearings per sweep (the recording's dwell annotations; world angle, counter-clockwise from east, "
              "an axis: z or z + 180)")
        for b in bearings:
            z = "-" if b["z_deg"] is None else f"{b['z_deg']:7.1f} deg"
            print(f"  {b['frequency_mhz']:.6f} MHz sweep {b['sweep']}: {z}  ({b['angles_heard']} of {b['angles']} "
                  f"angles heard{'; ' + b['reason'] if b['reason'] else ''})")
    if args.json:
        write_json_atomic(args.json, {
            "bearings": bearings,
            "recording": str(rec.path), "sample_rate_hz": rec.sample_rate_hz, "center_mhz": rec.center_mhz,
            "duration_s": duration, "units": units, "calibration_db": cal, "frequencies_mhz": list(freqs),
            "detector": {"threshold_db": cfg.threshold_db, "pulse_width_s": cfg.pulse_width_s,
                         "bandwidth_khz": cfg.bandwidth_khz, "ppm": cfg.ppm},
            "pulses": [p.as_dict() for p in pulses]})
    return 0


def _sweep_bearings(dwells, pulses, freqs) -> list[dict]:
    """A bearing (``twin.bearing.fit_bearing``, default procedure) per sweep and frequency
    from the detections and the dwell annotations of a ``--sweep`` recording."""
    if not dwells:
        return []
    from twin.bearing import BearingParams, fit_bearing
    from twin.sdr.record import dwell_levels

    bp, out = BearingParams(), []
    for f in freqs:
        per_sweep = dwell_levels(dwells, pulses, f, bp.min_pulses)
        full = max(len(rows) for rows in per_sweep.values())
        for k, rows in sorted(per_sweep.items()):
            heard = sum(1 for r in rows if math.isfinite(r[1]))
            z, peak, reason = None, None, ""
            if len(rows) < full:
                reason = "the recording ends mid-sweep"
            elif heard < bp.min_angles:
                reason = f"{heard} angles heard (a bearing needs {bp.min_angles})"
            else:
                fit = fit_bearing([r[0] for r in rows], [r[1] for r in rows], bp)
                z, peak, reason = fit.z_rad, fit.peak_dbm, fit.reason
            out.append({"frequency_mhz": f, "sweep": k, "angles": len(rows), "angles_heard": heard,
                        "z_deg": None if z is None else round(math.degrees(z), 3), "peak_db": peak, "reason": reason})
    return out


def run_synth(args) -> int:
    _positive("--duration-s", args.duration_s)
    _positive("--sample-rate-hz", args.sample_rate_hz)
    if args.start_s < 0:
        raise CliError(f"--start-s: must not be negative, not {args.start_s:g}")
    if args.duration_s * args.sample_rate_hz > 2e9:
        raise CliError("--duration-s: more than 2e9 samples; record less or at a lower rate")
    scenario = load_from_args(args)
    from twin.sdr.record import synth_recording
    from twin.sdr.sigmf_io import RecordingError
    from twin.sdr.synth import FrontEnd

    if args.robot not in {r.name for r in scenario.robots}:
        names = ", ".join(r.name for r in scenario.robots)
        raise CliError(f"--robot {args.robot}: no such robot in {scenario.source or 'the scenario'} ({names})")
    try:
        front = FrontEnd(sample_rate_hz=args.sample_rate_hz, gain_db=args.gain_db, ppm=args.ppm, bits=args.bits)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    try:
        info = synth_recording(scenario, args.robot, args.out, args.duration_s, front, start_s=args.start_s,
                               servo_rad=math.radians(args.servo_deg), center_mhz=args.center_mhz,
                               datatype=args.datatype, cw=(args.cw_mhz, args.cw_dbm) if args.cw_mhz else None,
                               sweep=args.sweep)
    except (RecordingError, ValueError) as exc:
        raise CliError(str(exc)) from None
    print(f"{info['meta']}: {args.duration_s:g} s of {args.robot}'s SDR at {front.sample_rate_hz / 1e6:g} MS/s, "
          f"tuned to {info['center_mhz']:.6f} MHz; {len(info['tags'])} tags in the band "
          f"({', '.join(info['tags'])}), {info['pulses']} pulses annotated"
          + (f", {info['dwells']} sweep dwells" if args.sweep else ""))
    if info["left_out"]:
        print(f"outside the band (not recorded): {', '.join(info['left_out'])}", file=sys.stderr)
    if info["clipped"]:
        print(f"warning: {info['clipped']:.2%} of the samples clipped: lower --gain-db", file=sys.stderr)
    return 0
