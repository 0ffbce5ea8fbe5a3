"""GatherData planning benchmark (issue 16): PlaceSensors and the LKH tour for regions
covering 1 km^2 at U* = 16 m^2 and sigma = pi/12 (thousands of locations; target under
10 s), and the tour length against the Lemma 9.2 bound.

Regions: a 1 km x 1 km square, or (``--lake``) the same area as four regions of a lake
with an island, where locations ashore are moved into water and legs are routed.
Prints the time of each step (best of ``--repeat``), the counts, the tour length, the
bound and their ratio, and whether two plans are identical (determinism).

    nice python benchmarks/bench_gather.py [--repeat N] [--u-star 16] [--sigma-deg 15] [--lake]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import shapely

from twin.gather.placement import place_sensors
from twin.gather.tour import plan_tour, route_length_m, tsp_lower_bound_m


def lake_case():
    """A 1.6 km x 1 km lake with an island, four regions of 0.25 km^2 each."""
    from twin.physics.navigation import WaterMap

    lake = shapely.box(0, 0, 1600, 1000).difference(shapely.box(700, 400, 900, 600))
    regions = shapely.union_all([shapely.box(x, y, x + 500, y + 500) for x, y in
                                 ((50, 0), (50, 500), (1050, 0), (1050, 500))])
    return regions, WaterMap(lake), WaterMap(lake, clearance_m=5.0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--u-star", type=float, default=16.0)
    ap.add_argument("--sigma-deg", type=float, default=15.0)
    ap.add_argument("--lake", action="store_true", help="four regions of a lake with an island")
    args = ap.parse_args()
    sigma = math.radians(args.sigma_deg)
    if args.lake:
        regions, water, goals = lake_case()
    else:
        regions, water, goals = shapely.box(0, 0, 1000, 1000), None, None
    start = (10.0, 10.0)
    best_p = best_t = math.inf
    orders = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        pl = place_sensors(regions, args.u_star, sigma, water=goals, start_xy=start if goals else None)
        t1 = time.perf_counter()
        tour = plan_tour(start, pl.locations_xy_m)
        t2 = time.perf_counter()
        best_p, best_t = min(best_p, t1 - t0), min(best_t, t2 - t1)
        orders.append(tour.order)
    lb = tsp_lower_bound_m(len(pl.covering_xy_m), pl.disjoint_radius_m)
    s = pl.summary()
    print(f"regions {regions.area / 1e6:.2f} km^2, U* {args.u_star:g} m^2, sigma {args.sigma_deg:g} deg: "
          f"R {pl.R_m:.2f} m, R' {pl.R_prime_m:.2f} m")
    print(f"covering points {s['covering_points']:,}, locations {s['locations']:,} "
          f"({s['locations_moved']} moved into water, up to {s['max_moved_m']:.1f} m)")
    print(f"PlaceSensors {best_p:.2f} s, tour {best_t:.2f} s, planning {best_p + best_t:.2f} s "
          f"(best of {args.repeat}; target < 10 s)")
    print(f"Eq 9.4 over the regions ({s['checked_points']:,} points): max {s['u_max_m2']:.1f} m^2, median "
          f"{s['u_median_m2']:.1f} m^2, above 5.5 U* = {s['bound_m2']:.0f} m^2: {100 * s['fraction_above_bound']:.2f} %")
    print(f"tour {tour.length_m:,.0f} m straight"
          + (f", {route_length_m(tour.xy(start, pl.locations_xy_m), water):,.0f} m routed" if water else "")
          + f"; Lemma 9.2 bound {lb:,.0f} m; ratio {tour.length_m / lb:.2f} "
          "(an upper estimate of SOL / OPT; Theorem 9.1: at most 28.9)")
    print(f"same tour every repeat: {all(np.array_equal(orders[0], o) for o in orders)}")


if __name__ == "__main__":
    main()
