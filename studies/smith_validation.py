"""Does the Smith walk reproduce the Smith model itself at high photon counts? (prints a table; not a test)

    python studies/smith_validation.py [--photons 1000000] [--seed 1] [--csv OUT] [--md OUT]

The record in reports/ is written by

    python studies/smith_validation.py --photons 1000000 --csv reports/smith_validation.csv --md reports/smith_validation.md

(about 20 CPU-s; not part of the campaign).  ``--md`` writes the table as markdown headed by the
commit it ran on (``git rev-parse HEAD``, marked with the files that differ from it among those the
run read: this script, the simcore modules it imported, reference_data/), the command line and the
run's wall and CPU time.

Two comparisons, each entry with its z-score ``(walk - reference) / combined standard error``:

* single scattering (order 1) of one interface against the exact quadrature
  (:func:`simcore.reference.microfacet.directional_albedo`): a conductor (index 0.42 + 2.35i) and
  a dielectric (1.5), reflected and transmitted, alpha 0.1 / 0.5 / 1.0, theta 0 / 45 / 85 deg;
* orders 1, 2 and 3+ against Heitz et al.'s released random walk
  (reference_data/heitz2016_random_walk.csv, 10^7 walks per row).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import pandas as pd

from record import command_line, git_commit  # noqa: E402  (studies/record.py)
from simcore.materials import MIRROR_ETA
from simcore.reference.microfacet import directional_albedo
from simcore.smith import exit_fraction, stack_walks
from simcore.tracer import EXIT_DOWN, EXIT_UP

ROOT = Path(__file__).resolve().parents[1]
CONDUCTOR = complex(0.42, 2.35)


def single_scattering(photons: int, seed: int):
    for label, eta in (("conductor", CONDUCTOR), ("dielectric", 1.5)):
        for alpha in (0.1, 0.5, 1.0):
            for theta in (0.0, 45.0, 85.0):
                w = stack_walks([eta], [alpha], theta, photons, seed)
                for kind, side in (("reflect", EXIT_UP), ("transmit", EXIT_DOWN)):
                    if kind == "transmit" and label == "conductor":
                        continue
                    mean, se = exit_fraction(w, side, [1])
                    ref = directional_albedo(theta, eta, alpha, kind=kind)
                    yield ("quadrature", label, alpha, theta, kind[0].upper() + "1", mean, se, ref, 0.0)


def heitz(photons: int, seed: int):
    with open(ROOT / "reference_data" / "heitz2016_random_walk.csv") as f:
        rows = list(csv.DictReader(f))
    cases = sorted({(r["material"], r["alpha"], r["theta_deg"], r["eta"]) for r in rows})
    for material, alpha, theta, eta in cases:
        index = MIRROR_ETA if material == "conductor_f1" else float(eta)
        w = stack_walks([index], [float(alpha)], float(theta), photons, seed)
        for r in rows:
            if (r["material"], r["alpha"], r["theta_deg"], r["eta"]) != (material, alpha, theta, eta):
                continue
            orders = {"1": [1], "2": [2], "3+": [3]}[r["order"]]
            for key, side in (("R", EXIT_UP), ("T", EXIT_DOWN)):
                if material == "conductor_f1" and key == "T":
                    continue
                mean, se = exit_fraction(w, side, orders)
                yield ("heitz2016", material, float(alpha), float(theta), key + r["order"], mean, se, float(r[key]),
                       float(r[key + "_se"]))


def markdown(lines: list[str], commit: str, command: str, seed: int, wall_s: float, cpu_s: float) -> str:
    return ("# The Smith walk against the Smith model (validation table)\n\n"
            f"Written by `{command}` (seed {seed}) on commit {commit}: {wall_s:.0f} s wall, {cpu_s:.0f} CPU-s. "
            "z = (smith - reference) / combined standard error. References: the exact quadrature of "
            "simcore/reference/microfacet.py (single scattering) and Heitz et al.'s released random walk "
            "(reference_data/heitz2016_random_walk.csv, 10^7 walks per row; orders 1, 2, 3+). "
            "Methods: docs/smith_model.md section 3.\n\n"
            "```\n" + "\n".join(lines) + "\n```\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photons", type=int, default=10**6)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--csv", help="also write the table here")
    ap.add_argument("--md", help="also write the table as markdown here, headed by its commit and command")
    args = ap.parse_args()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    header = ("reference", "surface", "alpha", "theta_deg", "term", "smith", "smith_se", "ref", "ref_se", "z")
    table = []
    lines = []

    def out(line: str):
        print(line, flush=True)
        lines.append(line)

    out(f"{header[0]:11s} {header[1]:13s} {'alpha':>5s} {'theta':>5s} {'term':>5s} {'smith':>9s} {'se':>8s} "
        f"{'ref':>9s} {'ref_se':>8s} {'z':>6s}")
    for source in (single_scattering, heitz):
        for row in source(args.photons, args.seed):
            ref_src, surface, alpha, theta, term, mean, se, ref, ref_se = row
            z = (mean - ref) / math.hypot(se, ref_se) if se or ref_se else 0.0
            table.append(row + (z,))
            out(f"{ref_src:11s} {surface:13s} {alpha:5.2f} {theta:5.0f} {term:>5s} {mean:9.5f} {se:8.5f} {ref:9.5f} "
                f"{ref_se:8.5f} {z:6.2f}")
    zs = [abs(r[-1]) for r in table]
    out(f"{len(zs)} entries, max |z| = {max(zs):.2f}, {sum(z > 3 for z in zs)} beyond 3, {sum(z > 2 for z in zs)} beyond 2 "
        f"(expected by chance: {0.0027 * len(zs):.2f} and {0.0455 * len(zs):.1f})")
    if args.csv:
        pd.DataFrame(table, columns=header).to_csv(args.csv, index=False)
    if args.md:
        text = markdown(lines, git_commit(__file__, "reference_data"), command_line(sys.argv), args.seed,
                        time.perf_counter() - wall0, time.process_time() - cpu0)
        Path(args.md).write_text(text)


if __name__ == "__main__":
    main()
