"""A plausible telemetry stream without the world: one boat on a lake, two tags."""

from __future__ import annotations

import math

import numpy as np

from twin.record.telemetry import ListSink, Telemetry


def synthetic_run(duration_s: float = 1800.0, seed: int = 1, wall_time0: float | None = None,
                  two_robots: bool = False) -> list[dict]:
    """Records of a made-up run: poses at 1 Hz, battery every 10 s, a 24-sample sweep and
    a bearing every 120 s, estimates, detections, messages, link changes, logs, run_end.
    ``wall_time0`` adds ``wall_time`` = wall_time0 + t_s to every record (hardware)."""
    rng = np.random.default_rng(seed)
    sink = ListSink()
    tel = Telemetry([sink])
    if wall_time0 is not None:
        emit0 = tel.emit

        def emit(kind, t_s, **f):  # hardware records carry wall-clock time
            emit0(kind, t_s, wall_time=wall_time0 + t_s, **f)

        tel.emit = emit  # type: ignore[method-assign]
    tags = {"a": (300.0, 150.0), "b": (100.0, 220.0)}
    robots = ["boat1"] + (["boat2"] if two_robots else [])
    tel.emit("run_start", 0.0, scenario="synthetic", seed=seed, origin_lat_lon=[44.99, -93.05],
             lake_outline_xy_m=[[0, 0], [400, 0], [400, 300], [0, 300]],
             islands_xy_m=[[[180, 120], [220, 120], [220, 180], [180, 180]]],
             tags=[{"name": n, "frequency_mhz": 48.5 + i, "true_xy_m": list(xy)} for i, (n, xy) in enumerate(tags.items())],
             robots=[{"name": r, "kind": "boat", "home_xy_m": [20.0, 20.0 + 10 * i]} for i, r in enumerate(robots)],
             precision_m=5.0, duration_s=duration_s, base_xy_m=[10.0, 10.0])
    for r in robots:
        tel.emit("phase", 0.0, robot=r, phase="search", detail="lanes")
        tel.emit("log", 0.0, level="info", text=f"{r}: search (lanes)", robot=r)
        tel.emit("path", 0.0, robot=r, name="lanes", points_xy_m=[[20, 20], [380, 20], [380, 60], [20, 60]])
    tel.emit("link", 0.0, a="boat1", b="base", up=True, distance_m=14.0)
    bearings = {r: 0 for r in robots}
    soc = {r: 1.0 for r in robots}
    est_n = {n: 0 for n in tags}
    last_est: dict[str, tuple] = {}
    sweep_id = 0
    t = 0.0
    while t < duration_s:
        t += 1.0
        for k, r in enumerate(robots):
            true = np.array([20 + 150 * (1 - math.cos(t / 300)), 20 + 10 * k + 100 * math.sin(t / 400) ** 2])
            est = true + rng.normal(0, 3.0, 2)
            tel.emit("pose", t, robot=r, true_xy_m=true.tolist(), est_xy_m=est.tolist(), heading_rad=t / 300 % (2 * math.pi),
                     fix=True)
            if t % 10 == 0:
                soc[r] -= 0.0005
                tel.emit("battery", t, robot=r, soc=soc[r], voltage_v=22.0 + 3 * soc[r], power_w=40.0 + rng.normal(0, 1),
                         energy_used_wh=100 * (1 - soc[r]))
            if t % 120 == 0:
                tag = "a" if (t // 120) % 2 else "b"
                sweep_id += 1
                heading = 0.3
                zt = math.atan2(tags[tag][1] - true[1], tags[tag][0] - true[0])
                for i in range(24):
                    servo = math.radians(15 * i)
                    world = servo + heading
                    heard = i % 7 != 3
                    rssi = -90 + 20 * math.cos(world - zt) ** 2 + rng.normal(0, 1) if heard else None
                    tel.emit("sample", t - 24 + i, robot=r, sweep_id=sweep_id, frequency_mhz=48.5, servo_rad=servo,
                             bearing_world_rad=world, rssi_dbm=rssi, n_pulses=2 if heard else 0)
                ok = (t // 120) % 5 != 4
                z = zt + rng.normal(0, 0.2)
                used = (z if (t // 120) % 3 else z + math.pi) if ok else None
                tel.emit("bearing", t, robot=r, sweep_id=sweep_id, tag=tag, frequency_mhz=48.5, ok=ok,
                         reason="ok" if ok else "no pulses", z_rad=z if ok else None, z_twin_rad=z + math.pi if ok else None,
                         used_rad=used, sensor_xy_m=est.tolist(), true_sensor_xy_m=true.tolist(), duration_s=24.0, n_samples=24)
                if ok:
                    bearings[r] += 1
                    est_n[tag] += 1
                    if est_n[tag] >= 2:
                        s = 40.0 / est_n[tag]
                        c = rng.uniform(-0.5, 0.5) * s * s * 0.5
                        cov = [[s * s, c], [c, 0.5 * s * s]]
                        mean = (np.array(tags[tag]) + rng.normal(0, s / 2, 2)).tolist()
                        last_est[tag] = (mean, cov)
                        tel.emit("estimate", t, tag=tag, mean_xy_m=mean, cov_m2=cov, n_bearings=est_n[tag], method="batch",
                                 target_m=5.0)
                        tel.emit("plan", t, robot=r, next_xy_m=[200.0, 150.0], why=f"most informative for {tag}")
                    tel.emit("detection", t, robot=r, tag=tag, frequency_mhz=48.5, rssi_dbm=-75.0, xy_m=est.tolist())
                tel.emit("circle", t, robot=r, tag=tag, center_xy_m=est.tolist(), radius_m=30.0, name="local_search")
            if t % 30 == 0:
                delivered = rng.uniform() > 0.2
                tel.emit("message", t, src=r, dst="base", delivered=bool(delivered), reason="ok" if delivered else "lost",
                         latency_s=0.05 if delivered else None, distance_m=100.0, topic="status")
        if t == duration_s // 2:
            tel.emit("link", t, a="boat1", b="base", up=False, distance_m=1100.0)
            tel.emit("log", t, level="warn", text="boat1: link to base lost", robot="boat1")
        if t == duration_s // 2 + 300:
            tel.emit("link", t, a="boat1", b="base", up=True, distance_m=900.0)
    for r in robots:
        tel.emit("phase", t, robot=r, phase="return home", detail="")
        tel.emit("log", t, level="info", text=f"{r}: return home (battery at {100 * soc[r]:.0f}%)", robot=r)
    summary = {
        "scenario": "synthetic", "seed": seed, "sim_time_s": t, "wall_time_s": 1.0, "events": 1000,
        "robots": {r: {"distance_m": 1000.0, "energy_wh": 10.0, "battery_soc_end": soc[r], "bearings": bearings[r],
                       "returned_home": True} for r in robots},
        "tags": {n: {"frequency_mhz": 48.5, "true_xy_m": list(xy), "estimate_xy_m": last_est.get(n, (None,))[0],
                     "cov_m2": last_est.get(n, (None, None))[1], "error_m": None, "uncertainty_m": None,
                     "localized": False, "time_to_localize_s": None} for n, xy in tags.items()},
    }
    tel.emit("run_end", t, summary=summary)
    return sink.records
