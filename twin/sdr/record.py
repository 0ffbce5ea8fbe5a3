"""``twin iq synth``: a recording of what one simulated robot's SDR would deliver.

The robot stands at its start (or wherever the world has it at ``start_s``: the world is
built, not run), the antenna at a fixed servo angle or turning as in a bearing, sweep
after sweep (``sweep``: ``twin.sdr.sweep.ServoSweep``; each dwell is annotated, kind
``dwell``, with its servo angle and the loop's world angle, so a bearing can be fitted
from the recording's detections: ``dwell_levels``); the tags in the tuned band pulse
through the twin's physics (``twin.sdr.scene``), and ``twin.sdr.synth`` turns them into
samples, one second at a time, each second's noise from its own generator (scenario
seed, robot, second): the same scenario and seed give the same file.
"""

from __future__ import annotations

import math

import numpy as np

from twin import rng as rngs

from .detector import USABLE_FRACTION
from .scene import receiver_scene
from .sigmf_io import RecordingWriter, pulse_annotation, tag_annotation
from .synth import Carrier, FrontEnd, synthesize, clipped_fraction

CHUNK_S = 1.0


def default_center_mhz(frequencies_mhz) -> float:
    """The middle of the tag list, rounded to 1 kHz."""
    return round(0.5 * (min(frequencies_mhz) + max(frequencies_mhz)), 3)


def synth_recording(scenario, robot: str, out, duration_s: float, front: FrontEnd, start_s: float = 0.0,
                    servo_rad: float = 0.0, center_mhz: float | None = None, datatype: str = "ci16_le",
                    cw: tuple[float, float] | None = None, bandwidth_hz: float = 5000.0, sweep: bool = False) -> dict:
    """Write the recording; returns ``meta`` path, ``center_mhz``, ``tags`` (in the band),
    ``left_out``, ``pulses`` (annotated), ``dwells`` (annotated, with ``sweep``) and the
    ``clipped`` share of samples. ``sweep``: the robot's bearing sweeps from ``start_s``,
    starting from the servo limit nearest ``servo_rad``."""
    from twin.world import World

    from .sweep import ServoSweep

    world = World(scenario)
    rob = next(r for r in world.robots if r.name == robot)
    rx = rob.receiver
    names = {t.frequency_mhz: t.name for t in scenario.tags}
    center = default_center_mhz(names) if center_mhz is None else float(center_mhz)
    half = USABLE_FRACTION * front.sample_rate_hz / 2.0 - bandwidth_hz / 2.0
    inside = sorted((f for f in names if abs(f - center) * 1e6 <= half))
    left_out = [names[f] for f in sorted(names) if f not in inside]
    if not inside:
        raise ValueError(f"no tag within +-{half / 1e6:.3f} MHz of {center:.6f} MHz: choose --center-mhz "
                         f"or a higher --sample-rate-hz")
    carriers = [Carrier(cw[0], cw[1])] if cw else []
    fs = front.sample_rate_hz
    n_total = int(round(duration_s * fs))
    servo = float(servo_rad)
    annotations = [tag_annotation(names[f], f, bandwidth_hz, n_total) for f in inside]
    how = f"servo {math.degrees(servo_rad):g} deg"
    if sweep:
        sw = ServoSweep.for_robot(scenario.robot(robot), start_s, start_s + duration_s, servo_rad)
        servo = sw.angle_at
        heading = float(rx.body.heading_at(start_s))
        how = f"bearing sweeps of {len([d for d in sw.dwells if d.sweep == 0])} angles ({sw.sweep_s():.0f} s each)"
        for d in sw.dwells:
            if d.t1_s <= start_s + duration_s:
                annotations.append(dwell_annotation(d, heading, start_s, fs))
    writer = RecordingWriter(out, fs, center, datatype, front.calibration_db,
                             description=f"twin iq synth: {scenario.name}, seed {scenario.seed}, robot {robot}, "
                                         f"{how}, from t = {start_s:g} s",
                             hardware=f"simulated SDR, gain {front.gain_db:g} dB, {front.ppm:g} ppm")
    clipped = 0.0
    try:
        for k, i0 in enumerate(range(0, n_total, int(round(CHUNK_S * fs)))):
            n = min(int(round(CHUNK_S * fs)), n_total - i0)
            t0 = start_s + i0 / fs
            scene = receiver_scene(rx, t0, t0 + n / fs, center, half, names, servo_rad=servo)
            scene.carriers = carriers
            x = synthesize(front, center, t0, n, scene, np.random.default_rng(rngs.stream_seed(scenario.seed, "iq", robot, k)))
            clipped += clipped_fraction(x) * n
            writer.write(x)
            for p in scene.pulses:
                if t0 <= p.t_s < t0 + n / fs:
                    annotations.append(pulse_annotation("pulse", p.tag, p.frequency_mhz, p.t_s - start_s, p.width_s,
                                                        fs, bandwidth_hz, power_dbm=p.power_dbm))
        meta = writer.close(annotations, {"twin:start_s": start_s, "twin:scenario": scenario.name,
                                          "twin:seed": scenario.seed})
    except BaseException:
        writer.abort()
        raise
    return {"meta": meta, "center_mhz": center, "tags": [names[f] for f in inside], "left_out": left_out,
            "pulses": sum(1 for a in annotations if a["twin:kind"] == "pulse"),
            "dwells": sum(1 for a in annotations if a["twin:kind"] == "dwell"),
            "clipped": clipped / max(1, n_total)}


def dwell_annotation(d, heading_rad: float, start_s: float, sample_rate_hz: float) -> dict:
    """A ``dwell`` annotation: one angle of a sweep, its samples, servo and world angle."""
    i0 = max(0, int(round((d.t0_s - start_s) * sample_rate_hz)))
    return {"core:sample_start": i0, "core:sample_count": max(1, int(round((d.t1_s - d.t0_s) * sample_rate_hz))),
            "core:label": f"sweep {d.sweep} angle {d.index}", "twin:kind": "dwell", "twin:sweep": d.sweep,
            "twin:t_s": round(d.t0_s - start_s, 6), "twin:dwell_s": round(d.t1_s - d.t0_s, 6),
            "twin:servo_deg": round(math.degrees(d.servo_rad), 6),
            "twin:world_deg": round(math.degrees(math.remainder(heading_rad + d.servo_rad, 2 * math.pi)), 6)}


def dwell_levels(dwells: list[dict], pulses, frequency_mhz: float, min_pulses: int = 2) -> dict[int, list]:
    """Per sweep, ``[(world angle rad, mean level of the pulses on frequency_mhz that
    overlap the dwell (nan under min_pulses), pulse count)]``: what
    ``twin.bearing.fit_bearing`` takes. ``pulses``: objects with ``t_s`` (from the
    recording's start), ``width_s``, ``frequency_mhz`` and ``mean_db`` (the detector's
    ``DetectedPulse``)."""
    mine = sorted((p.t_s, p.width_s, p.mean_db) for p in pulses if abs(p.frequency_mhz - frequency_mhz) < 1e-6)
    out: dict[int, list] = {}
    for a in sorted(dwells, key=lambda a: a["twin:t_s"]):
        t0, t1 = a["twin:t_s"], a["twin:t_s"] + a["twin:dwell_s"]
        vals = [v for t, w, v in mine if t < t1 and t + w > t0]  # as a listen counts them
        level = sum(vals) / len(vals) if len(vals) >= min_pulses else math.nan
        out.setdefault(int(a["twin:sweep"]), []).append((math.radians(a["twin:world_deg"]), level, len(vals)))
    return out
