"""Command line: parses arguments and calls the library; nothing else."""

import argparse
import json
import sys

import numpy as np

from . import __version__

MAX_LAT_DEG = 89.0  # the NED mechanization divides by cos(lat); refused closer to the poles


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit status 2, no usage dump
        sys.stderr.write(f"insbench: error: {message}\n")
        sys.exit(2)


def _positive(kind):
    def conv(text):
        try:
            x = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
        if not np.isfinite(x) or x <= 0:
            raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
        return x
    return conv


def _latitude(text):
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a latitude in degrees, got {text!r}")
    if not abs(x) <= MAX_LAT_DEG:
        raise argparse.ArgumentTypeError(
            f"expected a latitude within +-{MAX_LAT_DEG} deg (NED mechanization), got {text!r}")
    return x


def drift(args):
    """24 h perfect-sensor run: how much the integrator itself drifts."""
    from .drift import perfect_sensor_drift
    res = perfect_sensor_drift(args.motion, args.lat_deg, args.hours, args.rate_hz)
    if args.json:
        print(json.dumps(res))
    else:
        print(f"perfect sensors, {res['motion']}, {res['lat_deg']:g} deg N, {res['hours']:g} h "
              f"at {res['rate_hz']:g} Hz ({res['samples']:.3g} samples)")
        print(f"  max horizontal position error  {res['max_horizontal_error_m']:.3e} m")
        print(f"  final horizontal position error {res['final_horizontal_error_m']:.3e} m")
        print(f"  max attitude error             {res['max_attitude_error_rad']:.3e} rad")
        print(f"  max velocity error             {res['max_velocity_error_mps']:.3e} m/s")
        print(f"  wall time {res['wall_s']:.2f} s")
    return 0


def main(argv=None):
    from .motions import table4_motions
    p = _Parser(prog="insbench", description="test bench for ship's strapdown INS")
    p.add_argument("--version", action="version", version=f"insbench {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    d = sub.add_parser("drift", help="perfect-sensor run: the integrator's own drift")
    d.add_argument("--motion", default="stationary", choices=sorted(table4_motions()))
    d.add_argument("--lat-deg", type=_latitude, default=36.0)
    d.add_argument("--hours", type=_positive(float), default=24.0)
    d.add_argument("--rate-hz", type=_positive(float), default=100.0)
    d.add_argument("--json", action="store_true", help="print one JSON object")
    d.set_defaults(func=drift)
    args = p.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
