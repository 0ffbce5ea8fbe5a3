"""Screenshots of a recording in the real Rerun viewer at chosen points of ``sim_time``.

    python docs/screenshots.py run.rrd --at start=0.4h mid end --out docs/ [--size 1600x1000] [--width 1200]

Starts a headless viewer from this Python's environment (``rerun --headless``, driven by
``rr.Viewer``:
needs a graphics stack, e.g. Mesa's lavapipe: ``apt-get install mesa-vulkan-drivers``),
opens the file on the default layout, pauses at each time and saves
``OUT/viewer-<NAME>.png``, scaled to ``--width`` pixels and a 256-colour palette (Pillow)
to keep the files small.
Run it without a network (``unshare -n``) to see what a user sees offline: the map has
no tiles then. The viewer listens on a free port on 127.0.0.1 and quits at the end.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _seconds(text: str, end_s: float) -> float:
    if text == "end":
        return end_s
    if text.endswith("h"):
        return float(text[:-1]) * 3600.0
    if text.endswith("min"):
        return float(text[:-3]) * 60.0
    return float(text.rstrip("s"))


def _end_s(rrd: Path) -> float:
    from rerun.chunk import RrdReader

    end = 0.0
    for chunk in RrdReader(rrd).stream():
        if not chunk.is_static and "sim_time" in chunk.timeline_names:
            col = chunk.to_record_batch().column("sim_time")
            end = max(end, max(v for v in col.cast("int64").to_pylist() if v is not None) / 1e9)
    return end


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rrd", type=Path)
    ap.add_argument("--at", nargs="+", default=["start=0.4h", "mid", "end"],
                    help="[NAME=]TIME, TIME one of 600, 10min, 2.4h, mid, end (the file is viewer-NAME.png)")
    ap.add_argument("--out", type=Path, default=Path("docs"))
    ap.add_argument("--size", default="1600x1000", help="viewer window, logical points")
    ap.add_argument("--width", type=int, default=1200, help="width of the saved PNG (0: as taken)")
    ap.add_argument("--settle-s", type=float, default=8.0, help="wait after each seek before the shot")
    args = ap.parse_args(argv)
    import rerun as rr

    end = _end_s(args.rrd)
    times = []
    for at in args.at:
        name, _, t = at.rpartition("=")
        times.append((name or t.replace(".", "_"), end / 2 if t == "mid" else _seconds(t, end)))
    args.out.mkdir(parents=True, exist_ok=True)
    exe = Path(sys.executable).with_name("rerun")
    port = _free_port()
    # its own process group: `rerun` is a wrapper that starts the real viewer as a child
    proc = subprocess.Popen([str(exe) if exe.exists() else "rerun", "--headless", "--bind", "127.0.0.1", "--port", str(port),
                             "--window-size", args.size, "--hide-welcome-screen"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    viewer = None
    try:
        deadline = time.monotonic() + 120  # a software renderer on a busy machine is slow to start
        while viewer is None:
            try:
                viewer = rr.Viewer.connect(f"rerun+http://127.0.0.1:{port}/proxy")
            except ConnectionError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise
                time.sleep(1.0)
        viewer.open(str(args.rrd.resolve()))
        time.sleep(args.settle_s)
        for name, t_s in times:
            viewer.set_time("sim_time", duration=t_s, play_state="paused")
            time.sleep(args.settle_s)
            path = (args.out / f"viewer-{name}.png").resolve()
            viewer.save_screenshot(str(path))
            if args.width:
                from PIL import Image

                with Image.open(path) as im:
                    small = im.convert("RGB").resize((args.width, round(im.height * args.width / im.width)),
                                                     Image.LANCZOS)
                small.quantize(colors=256, method=Image.Quantize.FASTOCTREE).save(path, optimize=True)  # ~1/4 the size
            print(f"{path}: sim_time {t_s / 3600:.2f} h")
    finally:
        if viewer is not None:
            viewer.quit()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
    return 0


if __name__ == "__main__":
    sys.exit(main())
