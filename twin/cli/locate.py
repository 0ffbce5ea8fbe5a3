"""``twin locate BEARINGS.csv``: locate tags from bearings taken by hand.

    twin locate BEARINGS.csv [--method batch|ekf|mhekf|gsf] [--sigma-deg S]
                             [--ambiguous] [--confidence P] [--json FILE]

CSV with a header row.  Columns: ``tag,x_m,y_m,bearing_deg`` (x east, y north, local
metres) or ``tag,lat,lon,bearing_deg`` (WGS84 degrees), and optionally ``sigma_deg``
per row.  ``bearing_deg`` is the bearing as read in the field: degrees clockwise from
true north.  Blank lines and lines starting with ``#`` are ignored.

lat/lon rows are projected to local east/north metres with an equirectangular
projection about the mean of all points in the file (x = R cos(lat0) dlon,
y = R dlat, R = 6371008.8 m): accurate to well under a metre over a few kilometres;
the estimate is also given back as lat/lon.

Rows that cannot be read are reported on stderr as ``FILE:LINE: column: what is
wrong`` and skipped.  Exit status: 0 every tag located, 1 some tag could not be
located (too few bearings or degenerate geometry; reported), 2 nothing usable.
"""

from __future__ import annotations

import csv
import math
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from twin.scenario.errors import one_line

EARTH_RADIUS_M = 6371008.8
DEFAULT_SIGMA_DEG = 15.0
# limits: a field sheet holds tens of bearings; 2,000 rows take seconds with the slowest method (gsf)
MAX_CSV_BYTES = 1 << 20
MAX_ROWS = 2_000
MAX_COORD_M = 1e7  # |x_m|, |y_m|: local metres, or UTM-like eastings/northings
MIN_SIGMA_DEG = 0.01  # a hand-held antenna is never this precise; below it 1/sigma^2 stops meaning anything
MAX_ROW_ERRORS_SHOWN = 20


@dataclass
class Row:
    line: int
    tag: str
    a: float  # x_m or lat
    b: float  # y_m or lon
    bearing_deg: float
    sigma_deg: float | None


@dataclass
class ParsedCsv:
    geo: bool  # lat/lon rows
    rows: list[Row] = field(default_factory=list)
    errors: list[tuple[int, str, str]] = field(default_factory=list)  # (line, column, msg)


class CsvFileError(Exception):
    """The file as a whole cannot be used: one line ``FILE:LINE: column: message``."""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "locate",
        help="locate radio tags from hand-taken bearings (CSV)",
        description=(
            "Estimate each tag's position from bearings taken by hand (degrees clockwise "
            "from true north). CSV columns: tag,x_m,y_m,bearing_deg or "
            "tag,lat,lon,bearing_deg, optional sigma_deg."
        ),
    )
    p.add_argument("csv", metavar="BEARINGS.csv", help="bearings file")
    p.add_argument("--method", choices=["batch", "ekf", "mhekf", "gsf"], default="batch",
                   help="estimator (default: batch maximum likelihood)")
    p.add_argument("--sigma-deg", type=float, default=DEFAULT_SIGMA_DEG,
                   help="bearing noise std for rows without sigma_deg (default 15)")
    p.add_argument("--ambiguous", action="store_true",
                   help="bearings come from a symmetric antenna: b and b+180 are equally valid")
    p.add_argument("--confidence", type=float, default=0.95,
                   help="probability of the reported error ellipse (default 0.95)")
    p.add_argument("--json", metavar="FILE", default=None, help="also write the results as JSON")
    p.set_defaults(func=run_locate)


def _number(text: str, line: int, column: str, errors) -> float | None:
    try:
        v = float(text)
    except ValueError:
        errors.append((line, column, f"{text.strip()!r} is not a number" if text.strip()
                       else "empty"))
        return None
    if not math.isfinite(v):
        errors.append((line, column, f"{text.strip()!r} is not a finite number"))
        return None
    return v


def parse_bearings_csv(path: str | Path) -> ParsedCsv:
    """Read and check a bearings CSV; raises CsvFileError when the file is unusable
    (missing, no header, missing columns), otherwise collects per-row errors."""
    name = str(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_CSV_BYTES + 1)
    except OSError as exc:
        raise CsvFileError(f"{name}: cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_CSV_BYTES:
        raise CsvFileError(f"{name}:0: file is larger than {MAX_CSV_BYTES:,} bytes (the limit for a bearings file)")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise CsvFileError(f"{name}:{line}: not UTF-8 text (byte 0x{data[exc.start]:02x})") from None
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise CsvFileError(f"{name}:{line}: the text contains a NUL character (not a CSV file?)")

    header = None
    parsed: ParsedCsv | None = None
    n_data = 0
    for lineno, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        try:
            cells = next(csv.reader([raw]))
        except csv.Error as exc:
            if header is None:
                raise CsvFileError(f"{name}:{lineno}: header: {exc}") from None
            parsed.errors.append((lineno, "row", str(exc)))
            continue
        if header is None:
            header = [c.strip().lower() for c in cells]
            cols = {c: i for i, c in enumerate(header)}
            xy = "x_m" in cols and "y_m" in cols
            geo = "lat" in cols and "lon" in cols
            if xy and geo:
                raise CsvFileError(f"{name}:{lineno}: header: has both x_m,y_m and lat,lon; "
                                   "keep one pair")
            missing = [c for c in ("tag", "bearing_deg") if c not in cols]
            if not (xy or geo):
                missing.append("x_m,y_m (or lat,lon)")
            if missing:
                raise CsvFileError(f"{name}:{lineno}: header: missing column "
                                   f"{', '.join(missing)} (need tag,x_m,y_m,bearing_deg "
                                   "or tag,lat,lon,bearing_deg)")
            parsed = ParsedCsv(geo=geo)
            ca, cb = ("lat", "lon") if geo else ("x_m", "y_m")
            continue
        assert parsed is not None
        errs = parsed.errors
        n_data += 1
        if n_data > MAX_ROWS:
            raise CsvFileError(f"{name}:{lineno}: more than {MAX_ROWS:,} bearing rows (the limit for one file)")
        if len(cells) != len(header):
            errs.append((lineno, "row", f"expected {len(header)} columns, got {len(cells)}"))
            continue
        n_before = len(errs)
        tag = cells[cols["tag"]].strip()
        if not tag:
            errs.append((lineno, "tag", "empty"))
        elif len(tag) > 100 or not tag.isprintable():
            errs.append((lineno, "tag", "not a printable name of at most 100 characters"))
        a = _number(cells[cols[ca]], lineno, ca, errs)
        b = _number(cells[cols[cb]], lineno, cb, errs)
        brg = _number(cells[cols["bearing_deg"]], lineno, "bearing_deg", errs)
        sig = None
        if "sigma_deg" in cols and cells[cols["sigma_deg"]].strip():
            sig = _number(cells[cols["sigma_deg"]], lineno, "sigma_deg", errs)
            if sig is not None and not MIN_SIGMA_DEG <= sig < 180.0:
                errs.append((lineno, "sigma_deg", f"{sig:g} is not in [{MIN_SIGMA_DEG:g}, 180)"))
        if geo:
            if a is not None and not -90.0 <= a <= 90.0:
                errs.append((lineno, "lat", f"{a:g} is not in [-90, 90]"))
            if b is not None and not -180.0 <= b <= 180.0:
                errs.append((lineno, "lon", f"{b:g} is not in [-180, 180]"))
        else:
            for col, v in ((ca, a), (cb, b)):
                if v is not None and not abs(v) <= MAX_COORD_M:
                    errs.append((lineno, col, f"{v:g} m is beyond +-{MAX_COORD_M:g} m"))
        if brg is not None and not -360.0 <= brg <= 360.0:
            errs.append((lineno, "bearing_deg", f"{brg:g} is not in [-360, 360]"))
        if len(errs) == n_before:
            parsed.rows.append(Row(lineno, tag, a, b, brg, sig))
    if parsed is None:
        raise CsvFileError(f"{name}:1: header: no header row (empty file)")
    return parsed


def project_equirectangular(rows: list[Row]) -> tuple[list[tuple[float, float]], float, float]:
    """Local east/north metres of lat/lon rows about the mean point; returns
    (xy list, lat0_deg, lon0_deg).  Longitudes are unwrapped about the first point so a
    set straddling +-180 deg projects correctly."""
    ref_lon = rows[0].b
    dlons = [((r.b - ref_lon + 180.0) % 360.0) - 180.0 for r in rows]
    lat0 = sum(r.a for r in rows) / len(rows)
    lon0 = ref_lon + sum(dlons) / len(dlons)
    k = math.cos(math.radians(lat0))
    xy = [(EARTH_RADIUS_M * k * math.radians(d - (lon0 - ref_lon)),
           EARTH_RADIUS_M * math.radians(r.a - lat0)) for r, d in zip(rows, dlons)]
    lon0 = ((lon0 + 180.0) % 360.0) - 180.0
    return xy, lat0, lon0


def unproject_equirectangular(x_m: float, y_m: float, lat0: float, lon0: float
                              ) -> tuple[float, float]:
    """Inverse of ``project_equirectangular``: (lat_deg, lon_deg) of a local point."""
    lat = lat0 + math.degrees(y_m / EARTH_RADIUS_M)
    lon = lon0 + math.degrees(x_m / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return lat, ((lon + 180.0) % 360.0) - 180.0


def locate_tag(method: str, rows: list[Row], xy, sigma_deg: float, ambiguous: bool,
               confidence: float) -> dict:
    """Run one estimator over one tag's rows; returns the per-tag result record."""
    from twin.estimation import (
        compass_deg_to_math_rad,
        ellipse_axes,
        make_estimator,
        math_rad_to_compass_deg,
    )

    est = make_estimator(method, sigma_rad=math.radians(sigma_deg))
    rejected = []
    for r, p in zip(rows, xy):
        sig = math.radians(r.sigma_deg if r.sigma_deg is not None else sigma_deg)
        res = est.update(compass_deg_to_math_rad(r.bearing_deg), p, sigma_rad=sig,
                         ambiguous=ambiguous)
        if not res.accepted:
            rejected.append({"line": r.line, "reason": res.reason})
    if method == "batch":
        br = est.result()
        located, status, message = br.ok, br.status, br.message
    else:
        located = est.ready
        status = "ok" if located else "not_initialized"
        message = ("" if located else
                   "too few bearings or degenerate geometry to start the filter")
    x = est.estimate()
    C = est.covariance()
    rejected_lines = {j["line"] for j in rejected}
    ax = ellipse_axes(C, probability=confidence)
    return {
        "method": method,
        "bearings": len(est.measurements),
        "lines": [r.line for r in rows if r.line not in rejected_lines],
        "rejected": rejected,
        "located": bool(located),
        "status": status,
        "message": message,
        "estimate_xy_m": [float(x[0]), float(x[1])],
        "cov_m2": [[float(C[0, 0]), float(C[0, 1])], [float(C[1, 0]), float(C[1, 1])]],
        "ellipse": {
            "confidence": confidence,
            "semi_major_m": ax.semi_major_m,
            "semi_minor_m": ax.semi_minor_m,
            "orientation_rad": ax.orientation_rad,
            "major_axis_deg_from_north": float(
                math_rad_to_compass_deg(ax.orientation_rad) % 180.0),
        },
    }


def _locate_safely(args, rows: list[Row], xy) -> dict:
    """``locate_tag`` with floating-point trouble (extreme but legal geometry) reported as
    a tag not located, never as a warning or a traceback."""
    import numpy as np

    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            rec = locate_tag(args.method, rows, xy, args.sigma_deg, args.ambiguous, args.confidence)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        rec = None
        why = f"{type(exc).__name__}: {exc}"
    else:
        numbers = [*rec["estimate_xy_m"], *rec["cov_m2"][0], *rec["cov_m2"][1],
                   rec["ellipse"]["semi_major_m"], rec["ellipse"]["semi_minor_m"]]
        if all(math.isfinite(v) for v in numbers):
            return rec
        why = "the estimate or its covariance is not finite"
    return {"method": args.method, "bearings": len(rows), "lines": [r.line for r in rows], "rejected": [],
            "located": False, "status": "numerical_error",
            "message": f"the bearings' geometry is beyond what the estimator can compute ({why})",
            "estimate_xy_m": None, "cov_m2": None,
            "ellipse": {"confidence": args.confidence, "semi_major_m": None, "semi_minor_m": None,
                        "orientation_rad": None, "major_axis_deg_from_north": None}}


def run_locate(args) -> int:
    """Entry point of ``twin locate``; returns the exit status."""
    err = sys.stderr
    name = args.csv
    if not (MIN_SIGMA_DEG <= args.sigma_deg < 180.0):
        print(f"{name}: --sigma-deg: {args.sigma_deg:g} is not in [{MIN_SIGMA_DEG:g}, 180)", file=err)
        return 2
    if not 0.0 < args.confidence < 1.0:
        print(f"{name}: --confidence: {args.confidence:g} is not in (0, 1)", file=err)
        return 2
    try:
        parsed = parse_bearings_csv(name)
    except CsvFileError as exc:
        print(one_line(exc), file=err)
        return 2
    for line, column, msg in parsed.errors[:MAX_ROW_ERRORS_SHOWN]:
        print(one_line(f"{name}:{line}: {column}: {msg}"), file=err)
    if len(parsed.errors) > MAX_ROW_ERRORS_SHOWN:
        print(f"{name}: ... and {len(parsed.errors) - MAX_ROW_ERRORS_SHOWN} more unreadable value(s)", file=err)
    bad_lines = sorted({e[0] for e in parsed.errors})
    if bad_lines:
        shown = ", ".join(str(n) for n in bad_lines[:MAX_ROW_ERRORS_SHOWN])
        more = f" and {len(bad_lines) - MAX_ROW_ERRORS_SHOWN} more" if len(bad_lines) > MAX_ROW_ERRORS_SHOWN else ""
        print(f"{name}: skipped {len(bad_lines)} unreadable row(s): lines {shown}{more}", file=err)
    rows = parsed.rows
    if not rows:
        print(f"{name}: no usable bearings", file=err)
        return 2

    frame: dict = {"kind": "local_xy_m"}
    if parsed.geo:
        xy, lat0, lon0 = project_equirectangular(rows)
        frame = {"kind": "equirectangular", "origin_lat_deg": lat0, "origin_lon_deg": lon0,
                 "earth_radius_m": EARTH_RADIUS_M}
    else:
        xy = [(r.a, r.b) for r in rows]

    by_tag: dict[str, list[int]] = {}
    for i, r in enumerate(rows):
        by_tag.setdefault(r.tag, []).append(i)

    tags: dict[str, dict] = {}
    for tag, idx in by_tag.items():
        rec = _locate_safely(args, [rows[i] for i in idx], [xy[i] for i in idx])
        if parsed.geo and rec["estimate_xy_m"] is not None:
            lat, lon = unproject_equirectangular(*rec["estimate_xy_m"], lat0, lon0)
            rec["estimate_lat_lon"] = [lat, lon]
        tags[tag] = rec
        _print_tag(tag, rec, args)

    if args.json:
        from .common import write_json_atomic

        data = {
            "file": str(name),
            "method": args.method,
            "sigma_deg": args.sigma_deg,
            "ambiguous": bool(args.ambiguous),
            "frame": frame,
            "skipped_rows": [{"line": ln, "column": c, "error": m}
                             for ln, c, m in parsed.errors],
            "tags": tags,
        }
        try:
            write_json_atomic(args.json, data)
        except OSError as exc:
            print(f"{args.json}: cannot write: {exc.strerror or exc}", file=err)
            return 2
    return 0 if all(t["located"] for t in tags.values()) else 1


def _print_tag(tag: str, rec: dict, args) -> None:
    out = sys.stdout
    n = rec["bearings"]
    print(f"tag {tag}: {n} bearing{'s' if n != 1 else ''} used "
          f"(method {rec['method']}, default sigma {args.sigma_deg:g} deg"
          f"{', ambiguous' if args.ambiguous else ''})", file=out)
    for rj in rec["rejected"]:
        print(f"  line {rj['line']} not used: {rj['reason']}", file=out)
    if not rec["located"]:
        print(f"  not located: {rec['status']}: {rec['message']}", file=out)
        return
    x, y = rec["estimate_xy_m"]
    C = rec["cov_m2"]
    e = rec["ellipse"]
    pos = f"  estimate     x {x:10.1f} m east   y {y:10.1f} m north"
    if "estimate_lat_lon" in rec:
        lat, lon = rec["estimate_lat_lon"]
        pos += f"   (lat {lat:.6f}, lon {lon:.6f})"
    print(pos, file=out)
    print(f"  covariance   [[{C[0][0]:.1f}, {C[0][1]:.1f}], [{C[1][0]:.1f}, {C[1][1]:.1f}]] m^2"
          f"   (std x {math.sqrt(max(C[0][0], 0)):.1f} m, y {math.sqrt(max(C[1][1], 0)):.1f} m)",
          file=out)
    print(f"  {100 * e['confidence']:g}% ellipse  semi-axes {e['semi_major_m']:.1f} m x "
          f"{e['semi_minor_m']:.1f} m, major axis {e['major_axis_deg_from_north']:.1f} deg "
          "clockwise from north", file=out)
