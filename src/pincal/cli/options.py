"""Every command-line option's range and meaning, checked in one place before any work.

:data:`RANGES` holds, per command, the range of each numeric option (finite,
positive where it must be, within what makes physical sense);
:data:`MEANINGS` the checks that involve several options or a text's
content. :func:`check_options` runs both for a parsed command line, before
a file is read. :func:`check_sizes` then refuses, once the robot is known,
sizes that need more memory than the machine has, saying how much.

To add an option: add its :class:`Range` to its command's tuple (or a
check to its command's meaning function).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from pincal.records import dataclass
from pincal.errors import PincalError
from pincal.io.csv_checks import MAX_MAGNITUDE


@dataclass(frozen=True)
class Range:
    """The values a numeric option may take.

    Attributes:
        flag: The option as typed (``"--noise"``); its value is ``args.noise``.
        low: Smallest value (None: no bound below).
        high: Largest value (None: no bound above; the value must still be finite).
        unit: Unit named in the message ("m", "rad"), if any.
        low_open: The bound ``low`` itself is excluded.
        high_open: The bound ``high`` itself is excluded.
        off: A value outside the range that means "not asked for" (``--cv 0``).
    """

    flag: str
    low: float | None = None
    high: float | None = None
    unit: str = ""
    low_open: bool = False
    high_open: bool = False
    off: float | None = None

    @property
    def attribute(self) -> str:
        return self.flag.removeprefix("--").replace("-", "_")

    def check(self, value) -> None:
        """Raise PincalError unless ``value`` (None: option not given) is allowed."""
        if value is None or (self.off is not None and value == self.off):
            return
        number = float(value)
        inside = math.isfinite(number)
        if inside and self.low is not None:
            inside = number > self.low if self.low_open else number >= self.low
        if inside and self.high is not None:
            inside = number < self.high if self.high_open else number <= self.high
        if not inside:
            raise PincalError(f"{self.flag} must be {self.describe(isinstance(value, int))}, not {value!r}")

    def describe(self, integer: bool) -> str:
        kind = "an integer" if integer else "a finite number"
        unit = f" {self.unit}" if self.unit else ""
        low, high = _number_text(self.low), _number_text(self.high)
        if integer and self.low == 1 and self.high is None:
            text = "a positive integer"
        elif self.low is not None and self.high is not None:
            left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
            text = f"{kind} in {left}{low}, {high}{right}{unit}"
        elif self.low is not None:
            text = f"{kind} {'above' if self.low_open else 'of at least'} {low}{unit}"
        elif self.high is not None:
            text = f"{kind} {'below' if self.high_open else 'of at most'} {high}{unit}"
        else:
            text = kind
        return text + (f" (or {_number_text(self.off)}: off)" if self.off is not None else "")


def _number_text(value: float | None) -> str:
    return "" if value is None else str(value) if isinstance(value, int) else f"{value:g}"


_SEED = Range("--seed", 0, 2**63 - 1)
_MARKERS = Range("--markers", 1, 10_000)
_SESSIONS = Range("--sessions", 1, 10_000)
_FRAMES = Range("--frames", 1, 100)

#: Numeric options per command. Noise below 1 nm is below any instrument and above 1 m is no
#: measurement; the lever weighs orientation against position, 1 mm to 1 km per radian.
RANGES: dict[str, tuple[Range, ...]] = {
    "calibrate": (
        Range("--noise", 1e-9, 1.0, "m"),
        Range("--lever", 1e-3, 1e3, "m"),
        Range("--max-iterations", 1, 100_000),
        Range("--robust-factor", 1.0, 1e3),
        Range("--cv", 2, 100_000, off=0),
        Range("--holdout", 0.0, 1.0, low_open=True, high_open=True, off=0.0),
    ),
    "identify": (_MARKERS, Range("--rows", 1), _SEED, _SESSIONS, _FRAMES),
    "simulate": (
        Range("--n", 1),
        _SESSIONS,
        _FRAMES,
        Range("--spacing", 0.0, 10.0, "m", low_open=True),
        Range("--length", 0.0, 10.0, "m", low_open=True),
        Range("--noise", 0.0, 1.0, "m"),
        Range("--rotation-noise", 0.0, 1.0, "rad"),
        _MARKERS,
        _SEED,
        Range("--harmonic", 0.0, 0.1, "rad"),
        Range("--compliance", 0.0, 0.1, "rad/(N m)"),
        Range("--image-noise", 0.0, 100.0, "grey levels"),
        Range("--blur", 0.0, 20.0, "px"),
    ),
    "plan": (
        Range("--n", 1),
        Range("--candidates", 1),
        _MARKERS,
        Range("--noise", 1e-9, 1.0, "m"),
        Range("--margin", 0.0, 0.5, high_open=True),
        Range("--floor", -MAX_MAGNITUDE, MAX_MAGNITUDE, "m"),
        _SEED,
        Range("--duration", 0.0, 1e5, "s", low_open=True),
        Range("--period", 0.0, 1e5, "s", low_open=True),
        Range("--harmonics", 2, 100),
        Range("--rate", 0.0, 1e5, "Hz", low_open=True),
        Range("--time-limit", 0.0, 86400.0, "s", low_open=True),
        Range("--random", 1, 10_000),
    ),
    "demo": (_SEED,),
    "data": (),
    "dynamics": (),  # checked by pincal.cli.dynamics
    "import-ur": (),
    "import-images": (),
    "compensate": (),
    "dh": (),
    "validate": (Range("--same-target", 0.0, 1.0, "rad or m"),),
    "import-bag": (
        Range("--still-speed", 0.0, 10.0, "rad/s or m/s", low_open=True),
        Range("--min-still", 0.0, 3600.0, "s", low_open=True),
        Range("--settle", 0.0, 3600.0, "s"),
        Range("--tolerance", 0.0, 60.0, "s", low_open=True),
        Range("--max-spread", 0.0, 1.0, "m", low_open=True),
    ),
}


def numbers(text: str, count: int, flag: str) -> tuple[float, ...]:
    """``count`` comma-separated finite numbers of magnitude below :data:`MAX_MAGNITUDE`, from ``text``."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) and abs(v) < MAX_MAGNITUDE for v in values):
        raise PincalError(f"{flag} takes {count} comma-separated finite numbers below {MAX_MAGNITUDE:g} in magnitude, "
                          f"not '{text}'")
    return values


#: ``--prior L,A,O``: tolerances of joint lengths, angles and offsets (1 nm to 10 m, 1 nrad to pi rad): beyond
#: them a prior is no tolerance (1e-300 would overflow the weights, 1e300 is no prior: say ``none``).
_PRIOR = (Range("--prior length", 1e-9, 10.0, "m"), Range("--prior angle", 1e-9, math.pi, "rad"),
          Range("--prior offset", 1e-9, math.pi, "rad"))


def payload_option(text: str | None):
    """``--payload MASS,X,Y,Z`` (kg, m in the tool frame) as a point-mass payload of a recording, or None."""
    if text is None:
        return None
    from pincal.dynamics.recording import Payload

    values = numbers(text, 4, "--payload")
    if not values[0] > 0:
        raise PincalError(f"--payload: the mass must be positive, not {values[0]:g} kg")
    return Payload.point_mass(values[0], values[1:])


def prior_values(text: str) -> tuple[float, float, float] | None:
    """``--prior``: None for ``none``, the default's values for ``default``, else three tolerances in range."""
    from pincal.fit.prior import DEFAULT_PRIOR

    if text == "default":
        return DEFAULT_PRIOR.length, DEFAULT_PRIOR.angle, DEFAULT_PRIOR.offset
    if text == "none":
        return None
    try:
        values = numbers(text, 3, "--prior")
    except PincalError:
        values = ()
    if len(values) != 3 or not all(v > 0 for v in values):
        raise PincalError(f"--prior takes default, none or three positive numbers L,A,O, not '{text}'")
    for value, allowed in zip(values, _PRIOR):
        allowed.check(value)
    return values


def _calibrate(args: argparse.Namespace) -> None:
    from pincal.io.documents import check_document_path

    if args.offsets == "separate" and not args.offsets_file:
        raise PincalError("--offsets separate needs --offsets-file, where the offsets go")
    if args.cv and args.holdout:
        raise PincalError("give --cv or --holdout, not both")
    prior_values(args.prior)
    for flag, path in (("--offsets-file", args.offsets_file), ("--parameters", args.parameters),
                       ("--joint-corrections", args.joint_corrections)):
        if path:
            check_document_path(path, flag)
    _payload(args)


def _payload(args: argparse.Namespace) -> None:
    """``--payload`` parses (calibrate: also ``column``; simulate: a mass)."""
    from pincal.cli.models import payload

    payload(args.payload, allow_column=args.command == "calibrate")


def _simulate(args: argparse.Namespace) -> None:
    from pincal.io.documents import check_document_path

    if args.truth_joint_errors:
        check_document_path(args.truth_joint_errors, "--truth-joint-errors")
    _payload(args)


def _plan(args: argparse.Namespace) -> None:
    if args.n is not None and args.candidates < args.n:
        raise PincalError(f"need --n <= --candidates, not {args.n} and {args.candidates}")
    if args.box:
        box = numbers(args.box, 6, "--box")
        if not all(low < high for low, high in zip(box[:3], box[3:])):
            raise PincalError(f"--box takes X0,Y0,Z0,X1,Y1,Z1 with X0 < X1, Y0 < Y1, Z0 < Z1, not '{args.box}'")
    if args.cone:
        cone = numbers(args.cone, 7, "--cone")
        if math.hypot(*cone[3:6]) == 0.0:
            raise PincalError(f"--cone: the direction DX,DY,DZ must not be zero, in '{args.cone}'")
        if not 0.0 < cone[6] < math.pi:
            raise PincalError(f"--cone: the half angle must be in (0, pi) rad, not {cone[6]:g}")


#: Checks that involve several options, or what an option's text says, per command.
MEANINGS: dict[str, Callable[[argparse.Namespace], None]] = {"calibrate": _calibrate, "plan": _plan,
                                                             "simulate": _simulate}


def check_options(command: str, args: argparse.Namespace) -> None:
    """Refuse, before any work, an option outside its range or options that contradict each other.

    Raises:
        PincalError: Naming the option, what it must be and what was given.
    """
    if command == "simulate" and getattr(args, "dynamics", False):
        return  # a torque recording: pincal.cli.dynamics checks its own options (--noise is in N m there)
    for rule in RANGES[command]:
        rule.check(getattr(args, rule.attribute))
    meaning = MEANINGS.get(command)
    if meaning is not None:
        meaning(args)


def check_sizes(command: str, args: argparse.Namespace, robot) -> None:
    """Refuse sizes that need more memory than the machine has (``simulate``, ``plan``, ``identify``).

    The sizes of ``calibrate`` come from its data: see :func:`check_fit_size`.
    """
    from pincal.model.parametrisation import parametrise
    from pincal.cli.resources import check_memory, design_bytes, simulation_bytes

    if command == "simulate":
        cells = robot.n_joints + 3 * args.markers + 4
        check_memory(f"simulating --n {args.n} rows", simulation_bytes(args.n, cells))
    elif command in ("plan", "identify"):
        pose = args.measure == "pose"
        size = parametrise(robot, tool="pose").size if pose else parametrise(robot, args.markers).size
        count, flag = (args.candidates, "--candidates") if command == "plan" else (args.rows, "--rows")
        per_configuration = 6 if pose else 3 * args.markers
        check_memory(f"{flag} {count} with {size} parameters", design_bytes(count, per_configuration, size))


def check_fit_size(table, n_parameters: int, local_parameters: int = 0) -> None:
    """Refuse a data set whose fit needs more memory than the machine has (before the fit).

    ``local_parameters``: those the fit eliminates block by block (many markers), if any.
    """
    from pincal.cli.resources import check_memory, fit_bytes

    residuals = 3 * table.n_rows * table.n_markers + (3 * table.n_rows if table.orientations is not None else 0)
    check_memory(
        f"{table.source}: {table.n_rows} rows of {table.n_markers} marker(s) ({residuals} residuals, "
        f"{n_parameters} parameters)",
        fit_bytes(residuals, n_parameters, local_parameters),
    )
