"""Command line: ``simcore run | table | plan | pbrdf``.

Bad input is reported as one line ``simcore: error: FIELD: problem (allowed: RANGE)`` with
exit code 2, before any work starts and without leaving partial output.  Ctrl-C (SIGINT) ends a
run with the one line ``simcore: interrupted``, leaving no output a later step trusts; as a
program, ``simcore`` then dies by SIGINT, so that a calling shell or workflow sees the interrupt
(:func:`entry_point`).
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
from pathlib import Path

from .engine import RunOptions
from .errors import InputError
from .io import atomic_path
from .plan import make_plan
from .run import run_scene
from .scene import load_scene


#: Allowed values of the numeric flags, for one-line messages on a malformed value.
FLAG_RANGES = {
    "--theta": "[0, 90) degrees", "--photons": "1..1e10", "--seed": "0..2^63-1", "--workers": "1..256",
    "--tolerance": "(0, 1)", "--max-interactions": "1..100000", "--grid-deg": "[0.1, 45]",
    "--chunk-photons": "1..1e10", "--batches": "1..1024", "--event-mixture": "[0, 1)",
    "--incidence-angles": "4..90", "--grid": "NPHI,NTHETA_D,NTHETA_H",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse prints usage + message otherwise)
        match = re.match(r"argument ([-\w/]+): (.*)", message)
        if match:
            flag = match.group(1).split("/")[-1]
            raise InputError(flag, match.group(2), FLAG_RANGES.get(flag))
        raise InputError("arguments", message)


def _int(text):
    """A whole number: exact for integer literals (63-bit seeds), ``1e6``-style otherwise."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not value.is_integer():
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}")
    return int(value)


_PBRDF_GRID = (61, 46, 90)  # simcore.export.pbrdf.DEFAULT_GRID (not imported: the CLI starts fast)


def _grid(text):
    """``NPHI,NTHETA_D,NTHETA_H``: three whole numbers."""
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected NPHI,NTHETA_D,NTHETA_H, got {text!r}")
    return tuple(_int(p.strip()) for p in parts)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="simcore", description="Polarisation-aware brute-force micro-facet BRDF simulator.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="trace photons for one scene and incidence angle")
    r.add_argument("scene", help="scene YAML file")
    r.add_argument("--theta", type=float, required=True, help="incidence angle from the mean normal, degrees, [0, 90)")
    r.add_argument("--photons", type=_int, default=10**6, help="photons launched (default 1e6)")
    r.add_argument("--seed", type=_int, default=1, help="random seed (default 1)")
    r.add_argument("--out", default="out", help="output directory (default ./out)")
    r.add_argument("--mueller", action="store_true", help="accumulate full Mueller matrices")
    r.add_argument("--lower-sensor", action="store_true", default=None, help="record the lower (transmission) sensor")
    r.add_argument("--polarisation", choices=None, help="polarised | unpolarised | both (default: the scene's)")
    r.add_argument("--workers", type=_int, default=None, help="workers (default: all cores)")
    r.add_argument("--parallel", default=None, help="threads | processes: how several workers run (default: simcore.engine.PARALLEL)")
    r.add_argument("--tolerance", type=float, default=None, help="skip polarisation if the bound on max DM is below this (fast Smith model first, brute-force pilot if it straddles)")
    r.add_argument("--max-interactions", type=_int, default=256, help="bounce cap per photon (counted)")
    r.add_argument("--chunk-photons", type=_int, default=None,
                   help="photons per seeded chunk (default 65536; the random stream depends on it)")
    r.add_argument("--batch-images", action="store_true",
                   help="also write batches.npz: S0 images of the independent batches (for intervals)")
    r.add_argument("--batches", type=_int, default=None,
                   help="independent batches: chunk c is summed into batch c mod this (default 8); with --chunk-photons it sets the random streams")
    r.add_argument("--event-mixture", type=float, default=0.0,
                   help="defensive mixture beta of the event choice: reflect with (1 - beta) R + beta/2 (default 0: R)")
    r.add_argument("--model", default="heightfield",
                   help="transport model: heightfield (meshes traced, the default) | smith (position-free Smith walk)")

    t = sub.add_parser("table", help="write the sensor of a run as a long CSV table")
    t.add_argument("dir", help="run directory (holds summary.json and sensor.exr)")
    t.add_argument("--out", required=True, help="CSV file to write")
    t.add_argument("--grid-deg", type=float, default=2.0, help="cell size in degrees (default 2)")

    pb = sub.add_parser("pbrdf", help="write the Mueller-matrix BRDF as a Mitsuba 3 measured_polarized table")
    pb.add_argument("scene", help="scene YAML file (isotropic, 5 wavelengths in 450-650 nm)")
    pb.add_argument("--out", required=True, help="table to write, FILE.pbsdf (beside it FILE.errors.npz and FILE.json)")
    pb.add_argument("--photons", type=_int, default=10**6, help="photons per incidence angle (default 1e6)")
    pb.add_argument("--incidence-angles", type=_int, default=10,
                    help="K incidence angles at (j + 1/2) 90/K degrees, j = 0..K-1 (default 10)")
    pb.add_argument("--grid", type=_grid, default=None,
                    help="table nodes NPHI,NTHETA_D,NTHETA_H (default %s)" % ",".join(map(str, _PBRDF_GRID)))
    pb.add_argument("--seed", type=_int, default=1, help="random seed (default 1)")
    pb.add_argument("--workers", type=_int, default=None, help="workers (default: all cores)")
    pb.add_argument("--nonpol-out", default=None,
                    help="also write the non-polarised estimate of the same paths as a second table")

    pl = sub.add_parser("plan", help="print which effects a run simulates and which it skips")
    pl.add_argument("scene")
    pl.add_argument("--mueller", action="store_true")
    pl.add_argument("--lower-sensor", action="store_true", default=None)
    pl.add_argument("--polarisation", default=None)
    return p


#: main's status after Ctrl-C (128 + SIGINT, what a shell reports for a program killed by it)
INTERRUPTED = 130


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return _dispatch(args)
    except InputError as exc:
        print(f"simcore: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("simcore: interrupted", file=sys.stderr)
        return INTERRUPTED
    except BrokenPipeError:  # e.g. `simcore plan X | head`
        sys.stderr.close()
        return 0


def _dispatch(args) -> int:
    if args.command == "run":
        scene = load_scene(args.scene)
        opts = RunOptions(
            theta_deg=args.theta, photons=args.photons, seed=args.seed, mueller=args.mueller,
            lower_sensor=args.lower_sensor, polarisation=args.polarisation, workers=args.workers, parallel=args.parallel,
            tolerance=args.tolerance, progress=sys.stderr.isatty(), max_interactions=args.max_interactions,
            batch_images=args.batch_images, model=args.model, event_mixture=args.event_mixture,
            **({"chunk_photons": args.chunk_photons} if args.chunk_photons is not None else {}),
            **({"batches": args.batches} if args.batches is not None else {}),
        )
        opts.validate()
        summary = run_scene(scene, opts, args.out)
        c, tm = summary["counters"], summary["timing"]
        print(f"{scene.name} theta={args.theta:g}: {c['hit']} hits, {c['sensor_up']} up, "
              f"{tm['trace_s']:.2f} s tracing -> {args.out}")
        return 0
    if args.command == "table":
        from .analysis.table import sensor_table  # pandas: imported only for this command

        out = Path(args.out)
        if out.parent and not out.parent.exists():
            raise InputError("--out", f"folder {out.parent} does not exist")
        df = sensor_table(args.dir, args.grid_deg)
        try:
            with atomic_path(out) as tmp:
                df.to_csv(tmp, index=False)
        except OSError as exc:
            raise InputError("--out", f"cannot write {out}: {exc.strerror or exc}", "a writable file path") from None
        print(f"{len(df)} rows -> {out}")
        return 0
    if args.command == "pbrdf":
        from .export.pbrdf_export import PbrdfOptions, export  # numpy-heavy: imported only for this command

        scene = load_scene(args.scene)
        opts = PbrdfOptions(photons=args.photons, incidence_angles=args.incidence_angles, seed=args.seed,
                            workers=args.workers, progress=sys.stderr.isatty(),
                            **({"grid": args.grid} if args.grid is not None else {}))
        record = export(scene, args.out, opts, nonpol_out=args.nonpol_out)
        print(f"{scene.name}: {len(record['incidence_deg'])} incidence angles x {args.photons} photons, "
              f"{record['size_bytes'] / 1e6:.1f} MB, {record['timing']['total_s']:.1f} s -> {args.out}")
        return 0
    if args.command == "plan":
        scene = load_scene(args.scene)
        if args.polarisation not in (None, "polarised", "unpolarised", "both"):
            raise InputError("--polarisation", repr(args.polarisation), "polarised, unpolarised, both")
        print(make_plan(scene, args.polarisation, args.mueller, args.lower_sensor).describe())
        return 0
    raise InputError("command", args.command)


def entry_point() -> None:
    """``simcore`` as a program: exit with :func:`main`'s status; after Ctrl-C, once the message is
    out, die by SIGINT with its default action, as Cracauer's rules for SIGINT ask of a program
    that handles it (https://www.cons.org/cracauer/sigint.html) and CPython does for an uncaught
    KeyboardInterrupt (bpo-1054041): the exit status is then the same whichever point of the run
    the interrupt reached."""
    status = main()
    if status == INTERRUPTED:
        sys.stderr.flush()
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)
    sys.exit(status)


if __name__ == "__main__":
    entry_point()
