"""SigMF recordings through the ``sigmf`` package: read any complex single-channel one,
write ours with the tag list and pulses as annotations.

A recording is ``NAME.sigmf-meta`` (JSON) beside ``NAME.sigmf-data`` (raw samples).
Read: ``core:datatype`` any complex type the package reads (``ci16_le``, ``cf32_le``,
``ci8``, ``cu8``, ...; integers scaled to +-1 full scale), the first capture's
``core:frequency`` as the tuning (or given), ``core:sample_rate``. Our extension
namespace ``twin`` adds ``twin:calibration_db`` (dBm = dBFS + it) to the global object
and ``twin:kind`` to annotations: ``tag`` (one per tag in the band, over the whole
recording, ``twin:frequency_mhz``), ``pulse`` (a true pulse of a synthesized recording,
``twin:power_dbm``) or ``detection`` (a pulse the live detector found, ``twin:snr_db``).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

EXTENSION = {"name": "twin", "version": "1.0.0", "optional": True}
WRITE_TYPES = ("ci16_le", "cf32_le")


class RecordingError(ValueError):
    """A recording that cannot be read or written: the message is one line, ``FILE: what``."""


def base_path(path: str | os.PathLike) -> Path:
    """``rec``, ``rec.sigmf-meta`` and ``rec.sigmf-data`` all name the recording ``rec``."""
    p = Path(path)
    if p.suffix in (".sigmf-meta", ".sigmf-data"):
        return p.with_suffix("")
    return p


@dataclass
class Recording:
    """An open recording: ``read(start, count)`` gives complex64 samples (FS units)."""

    path: Path
    sample_rate_hz: float
    center_mhz: float
    sample_count: int
    datatype: str
    calibration_db: float | None
    annotations: list[dict] = field(default_factory=list)
    handle: object = None

    def read(self, start: int, count: int) -> np.ndarray:
        count = max(0, min(count, self.sample_count - start))
        if count == 0:
            return np.empty(0, np.complex64)
        return np.asarray(self.handle.read_samples(start, count), dtype=np.complex64)

    def segments(self) -> list[tuple[int, int, float, float]]:
        """``(sample_start, count, center_mhz, t_s)`` per capture (a live recording has one
        per listening window, ``twin:t_s`` its mission time; else ``start / fs``)."""
        caps = sorted(self.handle.get_captures(), key=lambda c: c.get("core:sample_start", 0)) if self.handle else []
        if not caps:
            return [(0, self.sample_count, self.center_mhz, 0.0)]
        out = []
        for i, c in enumerate(caps):
            start = int(c.get("core:sample_start", 0))
            end = int(caps[i + 1].get("core:sample_start", self.sample_count)) if i + 1 < len(caps) else self.sample_count
            freq = c.get("core:frequency")
            center = float(freq) / 1e6 if isinstance(freq, (int, float)) and i else self.center_mhz
            t = c.get("twin:t_s")
            out.append((start, end - start, center, float(t) if isinstance(t, (int, float)) else start / self.sample_rate_hz))
        return [seg for seg in out if seg[1] > 0]

    def annotated(self, kind: str) -> list[dict]:
        return [a for a in self.annotations if a.get("twin:kind") == kind]

    def tag_frequencies_mhz(self) -> list[float]:
        """The tag list of the recording's annotations (ours), in MHz."""
        return sorted({float(a["twin:frequency_mhz"]) for a in self.annotated("tag") if "twin:frequency_mhz" in a})


def open_recording(path: str | os.PathLike, center_mhz: float | None = None) -> Recording:
    """Open ``path`` (``.sigmf-meta``, ``.sigmf-data`` or the base name); RecordingError
    with one line when it is missing, not SigMF, or not complex single-channel samples."""
    from sigmf import sigmffile
    from sigmf.error import SigMFError

    base = base_path(path)
    meta = base.with_suffix(".sigmf-meta")
    if not meta.is_file():
        raise RecordingError(f"{meta}: no such recording")
    if not base.with_suffix(".sigmf-data").is_file():
        raise RecordingError(f"{base.with_suffix('.sigmf-data')}: the recording's samples are missing")
    try:
        handle = sigmffile.fromfile(str(meta), skip_checksum=True)
    except (SigMFError, json.JSONDecodeError, KeyError, ValueError, TypeError) as exc:
        raise RecordingError(f"{meta}: not a readable SigMF recording: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    glob = handle.get_global_info()
    dtype = str(glob.get("core:datatype", ""))
    if not dtype.startswith("c"):
        raise RecordingError(f"{meta}: global.core:datatype: {dtype or 'missing'}: complex (I/Q) samples are needed")
    if int(glob.get("core:num_channels", 1) or 1) != 1:
        raise RecordingError(f"{meta}: global.core:num_channels: only single-channel recordings are read")
    rate = glob.get("core:sample_rate")
    if not isinstance(rate, (int, float)) or rate <= 0:
        raise RecordingError(f"{meta}: global.core:sample_rate: missing or not positive")
    if center_mhz is None:
        caps = handle.get_captures()
        freq = caps[0].get("core:frequency") if caps else None
        if not isinstance(freq, (int, float)):
            raise RecordingError(f"{meta}: captures[0].core:frequency: missing (give the tuning with --center-mhz)")
        center_mhz = float(freq) / 1e6
    cal = glob.get("twin:calibration_db")
    return Recording(meta, float(rate), float(center_mhz), int(handle.sample_count), dtype,
                     float(cal) if isinstance(cal, (int, float)) else None, list(handle.get_annotations()), handle)


def tag_annotation(name: str, frequency_mhz: float, bandwidth_hz: float, n_samples: int) -> dict:
    return {"core:sample_start": 0, "core:sample_count": int(n_samples), "core:label": name,
            "core:freq_lower_edge": frequency_mhz * 1e6 - bandwidth_hz / 2,
            "core:freq_upper_edge": frequency_mhz * 1e6 + bandwidth_hz / 2,
            "twin:kind": "tag", "twin:frequency_mhz": frequency_mhz}


def pulse_annotation(kind: str, label: str, frequency_mhz: float, t_s: float, width_s: float, sample_rate_hz: float,
                     bandwidth_hz: float, **levels) -> dict:
    """A ``pulse`` (true) or ``detection`` annotation; ``levels``: ``power_dbm`` or the
    detector's ``snr_db``, ``mean_db``... (stored as ``twin:NAME``)."""
    a = {"core:sample_start": max(0, int(round(t_s * sample_rate_hz))),
         "core:sample_count": max(1, int(round(width_s * sample_rate_hz))), "core:label": label,
         "core:freq_lower_edge": frequency_mhz * 1e6 - bandwidth_hz / 2,
         "core:freq_upper_edge": frequency_mhz * 1e6 + bandwidth_hz / 2, "twin:kind": kind,
         "twin:frequency_mhz": frequency_mhz, "twin:t_s": round(t_s, 6)}
    a.update({f"twin:{k}": (round(v, 3) if isinstance(v, float) else v) for k, v in levels.items()})
    return a


class RecordingWriter:
    """Writes a recording as samples come (``write``), its metadata at ``close``. Both
    files appear only at ``close`` (temporary names until then; ``abort`` removes them)."""

    def __init__(self, path: str | os.PathLike, sample_rate_hz: float, center_mhz: float, datatype: str = "ci16_le",
                 calibration_db: float | None = None, description: str = "", hardware: str = "") -> None:
        if datatype not in WRITE_TYPES:
            raise RecordingError(f"{path}: datatype {datatype}: one of {', '.join(WRITE_TYPES)}")
        self.base = base_path(path)
        self.data_path = self.base.with_suffix(".sigmf-data")
        self.meta_path = self.base.with_suffix(".sigmf-meta")
        self.sample_rate_hz, self.center_mhz, self.datatype = float(sample_rate_hz), float(center_mhz), datatype
        self.calibration_db, self.description, self.hardware = calibration_db, description, hardware
        self._dir = self.base.with_name(f".{self.base.name}.sigmf-part")  # both files, until close
        self._tmp = self._dir / self.data_path.name
        try:
            self._dir.mkdir(exist_ok=True)
            self._fh = open(self._tmp, "wb")
        except OSError as exc:
            raise RecordingError(f"{self.data_path}: cannot write: {exc.strerror or exc}") from None
        self.n = 0
        self.clipped = 0
        self.captures: list[dict] = [{"core:sample_start": 0, "core:frequency": self.center_mhz * 1e6}]

    def write(self, x: np.ndarray, center_mhz: float | None = None, t_s: float | None = None) -> None:
        """Append samples; with ``t_s`` (mission time of ``x[0]``) they start a new
        capture (a listening window), at ``center_mhz`` when given."""
        x = np.asarray(x, dtype=np.complex64)
        if t_s is not None:
            cap = {"core:sample_start": self.n,
                   "core:frequency": (self.center_mhz if center_mhz is None else center_mhz) * 1e6,
                   "twin:t_s": round(float(t_s), 9)}
            if self.n == 0:
                self.captures = [cap]
            else:
                self.captures.append(cap)
        if self.datatype == "cf32_le":
            self._fh.write(x.view(np.float32).astype("<f4").tobytes())
        else:
            iq = x.view(np.float32) * 32768.0
            self.clipped += int(np.count_nonzero((iq >= 32767.5) | (iq < -32768.0)))
            self._fh.write(np.clip(np.round(iq), -32768, 32767).astype("<i2").tobytes())
        self.n += x.size

    def close(self, annotations: list[dict] = (), extra_global: dict | None = None) -> Path:
        """Finish: the metadata (with ``annotations`` sorted by start) beside the samples.
        Returns the ``.sigmf-meta`` path."""
        from sigmf import SigMFFile

        self._fh.close()
        glob = {"core:datatype": self.datatype, "core:sample_rate": self.sample_rate_hz,
                "core:extensions": [dict(EXTENSION)], "core:recorder": "twin"}
        if self.description:
            glob["core:description"] = self.description
        if self.hardware:
            glob["core:hw"] = self.hardware
        if self.calibration_db is not None:
            glob["twin:calibration_db"] = float(self.calibration_db)
        glob.update(extra_global or {})
        meta_tmp = self._dir / self.meta_path.name
        try:
            handle = SigMFFile(data_file=str(self._tmp), global_info=glob)
            for cap in self.captures:
                handle.add_capture(cap["core:sample_start"],
                                   metadata={k: v for k, v in cap.items() if k != "core:sample_start"})
            for a in sorted(annotations, key=lambda a: a["core:sample_start"]):
                meta = {k: v for k, v in a.items() if k not in ("core:sample_start", "core:sample_count")}
                handle.add_annotation(a["core:sample_start"], a.get("core:sample_count"), metadata=meta)
            handle.validate()  # the SigMF schema, extensions included
            with open(meta_tmp, "w", encoding="utf-8") as fh:
                handle.dump(fh, pretty=True)
            os.replace(self._tmp, self.data_path)
            os.replace(meta_tmp, self.meta_path)
            self._dir.rmdir()
        except BaseException:
            self.abort()
            raise
        return self.meta_path

    def abort(self) -> None:
        if not self._fh.closed:
            self._fh.close()
        for f in (self._tmp, self._dir / self.meta_path.name):
            if f.exists():
                f.unlink()
        if self._dir.exists():
            self._dir.rmdir()


def write_recording(path, samples: np.ndarray, sample_rate_hz: float, center_mhz: float, datatype: str = "ci16_le",
                    annotations: list[dict] = (), calibration_db: float | None = None, description: str = "") -> Path:
    """One call: ``samples`` (complex, FS units) as a recording. Returns the meta path."""
    w = RecordingWriter(path, sample_rate_hz, center_mhz, datatype, calibration_db, description)
    try:
        w.write(samples)
    except BaseException:
        w.abort()
        raise
    return w.close(annotations)
