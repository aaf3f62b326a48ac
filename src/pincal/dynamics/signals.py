"""From a recording to motion samples: resampled, low-pass filtered without phase lag, differentiated.

Steps, per recording:

1. **Clock.** The recorded clock is used. A step longer than ``gap_factor``
   median steps is a gap: the recording is cut there and each piece is
   processed on its own (nothing is interpolated across a gap). A piece
   whose clock jitters (steps spread by more than 1% of the median) is
   resampled onto a uniform grid at the median step: positions by a cubic
   spline through the samples, torques linearly.
2. **Cut-off.** Unless stated, chosen from the positions' spectrum (Welch):
   the motion's bandwidth is the frequency below which ``power_fraction``
   of a joint's position power lies (highest over the joints that move),
   and the cut-off is ``bandwidth_factor`` times it: the torques hold
   products of velocities and trigonometric terms of the positions, whose
   content reaches a few times the motion's bandwidth; above that is noise.
3. **Filter.** A Butterworth low-pass of ``order`` run forwards and
   backwards (``scipy.signal.sosfiltfilt``: zero phase), on the positions
   and on the torques alike, so both sides of ``tau = Y(q, qd, qdd) theta``
   see the same filter.
4. **Derivatives.** Velocities and accelerations of every joint, the last
   included, by second-order central differences of the filtered positions.
5. **Rows.** Samples within one cut-off period of a piece's ends are left
   out (filter transients). Fit rows are the filtered grid decimated to
   four samples per cut-off period (neighbours closer than that carry the
   same information and correlated noise); their regressor is filtered as
   the torques were before it is decimated (:mod:`pincal.dynamics.fit_rows`:
   both sides of the equation see one filter, whatever the model's
   nonlinearity, a Coulomb law's sign included). Scored rows are the recorded
   instants, with the raw recorded torque, for validation that no
   processing of the measurement can flatter.
"""

from __future__ import annotations

import math

import numpy as np

from pincal.records import dataclass
from pincal.dynamics.recording import TorqueRecording
from pincal.errors import DataError


#: Samples within this many cut-off periods of a piece's ends are left out (the filter's transients).
EDGE_PERIODS = 1.0


@dataclass(frozen=True)
class FilterSettings:
    """How the signals are filtered.

    Attributes:
        cutoff: Low-pass cut-off [Hz]; None: ``bandwidth_factor`` times the motion's bandwidth.
        order: Butterworth order (zero-phase: applied twice).
        bandwidth_factor: Cut-off over the motion's bandwidth.
        power_fraction: Share of the position power below the motion's bandwidth.
        gap_factor: A clock step longer than this many median steps is a gap.
        decimation: Fit-row spacing; None: a quarter of the cut-off period.
    """

    cutoff: float | None = None
    order: int = 4
    bandwidth_factor: float = 5.0
    power_fraction: float = 0.9999
    gap_factor: float = 3.0
    decimation: int | None = None


@dataclass(frozen=True, eq=False)
class Motion:
    """Joint-side motion and torques at some instants.

    Attributes:
        times: (M,) [s].
        q, qd, qdd: (M, n) positions [rad, m], velocities [/s], accelerations [/s^2].
        torques: (M, n) joint torques [N m, N] (NaN where not recorded).
        lines: (M,) the recording's file line of each instant (scored rows), or None (fit rows).
        model_torques: (M, n) the controller's model torque, or None.
        filtered_torques: (M, n) scored rows: the torques low-pass filtered as the fit's were, or None.
    """

    times: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    torques: np.ndarray
    lines: np.ndarray | None = None
    model_torques: np.ndarray | None = None
    filtered_torques: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        return len(self.times)


@dataclass(frozen=True, eq=False)
class Processed:
    """One recording after the signal stage.

    Attributes:
        source: The recording.
        fit: Filtered, decimated grid samples (filtered torques) for the fit.
        scored: The recorded instants away from the pieces' ends, with the raw torques, for validation.
        rate: The grid's sample rate [Hz].
        cutoff: The low-pass cut-off used [Hz].
        bandwidth: The motion's bandwidth the cut-off was chosen from [Hz] (None when stated).
        decimation: Fit-row spacing in grid samples.
        pieces: (start [s], end [s]) of each piece the clock gaps left.
        resampled: Whether the clock jittered and the pieces were resampled.
        steps: (shortest, median, longest) clock step [s].
        grid: The filtered grid (every piece, joined).
        piece_grids: The filtered grid of each piece long enough to keep (filtered torques included).
        fit_rows: Per kept piece, the grid indices of its fit rows.
        order: The Butterworth order.
        stride: The regressor is filtered on every ``stride``-th grid sample (the fit rows among them).
    """

    source: str
    fit: Motion
    scored: Motion
    rate: float
    cutoff: float
    bandwidth: float | None
    decimation: int
    pieces: tuple[tuple[float, float], ...]
    resampled: bool
    steps: tuple[float, float, float]
    grid: Motion
    piece_grids: tuple[Motion, ...]
    fit_rows: tuple[np.ndarray, ...]
    order: int
    stride: int = 1


def process(recording: TorqueRecording, settings: FilterSettings = FilterSettings(),
            cutoff: float | None = None) -> Processed:
    """Run the signal stage on ``recording`` (``cutoff`` [Hz] overrides the settings', e.g. a report's).

    Raises:
        DataError: Too few samples to filter, or a cut-off at or above the Nyquist frequency.
    """
    times = recording.times
    if len(times) < 8:
        raise DataError(f"{recording.source}: too few samples ({len(times)}) to filter and differentiate")
    steps = np.diff(times)
    median = float(np.median(steps))
    cuts = np.nonzero(steps > settings.gap_factor * median)[0] + 1
    bounds = list(zip(np.r_[0, cuts], np.r_[cuts, len(times)]))
    inner = np.delete(steps, cuts - 1)  # the steps inside the pieces
    jitter = bool(inner.size) and float((inner.max() - inner.min()) / median) > 0.01
    rate = 1.0 / median
    grids = [_grid(recording, start, stop, median, jitter) for start, stop in bounds]
    grids = [g for g in grids if g[0].size >= 8]
    if not grids:
        raise DataError(f"{recording.source}: every piece between clock gaps is shorter than 8 samples")
    stated = cutoff if cutoff is not None else settings.cutoff
    bandwidth = None
    if stated is None:
        bandwidth = motion_bandwidth([g[1] for g in grids], rate, settings.power_fraction)
        stated = settings.bandwidth_factor * bandwidth
        stated = min(stated, 0.4 * rate)
    if not 0.0 < stated < 0.5 * rate:
        raise DataError(f"{recording.source}: a {stated:g} Hz cut-off is not below the Nyquist frequency "
                        f"({0.5 * rate:g} Hz at {rate:g} Hz)")
    # The regressor is filtered on every stride-th grid sample (twelve per cut-off period: its Nyquist frequency
    # six cut-offs up, beyond its content), and the fit rows fall on that sub-grid.
    stride = max(1, int(rate / (12.0 * stated)))
    decimation = settings.decimation or stride * max(1, int(rate / (4.0 * stated)) // stride)
    stride = stride if decimation % stride == 0 else 1
    edge = int(math.ceil(EDGE_PERIODS * rate / stated))
    fits, scored, filtered_grids, kept, rows = [], [], [], [], []
    for grid_times, q, tau in grids:
        qf, qd, qdd, tauf = _filtered(q, tau, rate, stated, settings.order)
        filtered = Motion(grid_times, qf, qd, qdd, tauf)
        filtered_grids.append(filtered)
        keep = slice(edge, len(grid_times) - edge)
        if len(grid_times) <= 2 * edge:
            continue
        pick = np.arange(len(grid_times))[keep][::decimation]
        fits.append(Motion(grid_times[pick], qf[pick], qd[pick], qdd[pick], tauf[pick]))
        kept.append(filtered)
        rows.append(pick)
        scored.append(_at_recorded(recording, grid_times, qf, qd, qdd, tauf, edge))
    if not fits:
        raise DataError(f"{recording.source}: too few samples to filter at {stated:.3g} Hz (each piece needs more "
                        f"than {2 * edge} samples: one cut-off period is left out at both ends)")
    pieces = tuple((float(times[a]), float(times[b - 1])) for a, b in bounds)
    return Processed(recording.source, _joined(fits), _joined(scored), rate, float(stated), bandwidth, decimation,
                     pieces, bool(jitter), (float(steps.min()), median, float(steps.max())), _joined(filtered_grids),
                     tuple(kept), tuple(rows), settings.order, stride)


def motion_bandwidth(positions: list[np.ndarray], rate: float, fraction: float) -> float:
    """The frequency [Hz] below which ``fraction`` of each moving joint's position power lies (highest joint)."""
    from scipy.signal import welch

    best = 0.0
    longest = max(positions, key=len)
    length = len(longest)
    segment = min(length, 2 ** int(math.log2(max(length, 1))))  # one long window: fine frequency resolution
    frequencies, power = welch(longest, fs=rate, axis=0, nperseg=segment, detrend="constant")
    spread = np.ptp(longest, axis=0)
    for k in range(power.shape[1]):
        if spread[k] < 1e-3 or not np.isfinite(power[:, k]).all() or power[:, k].sum() <= 0:
            continue  # a joint that hardly moves says nothing of the motion's band
        cumulative = np.cumsum(power[:, k]) / power[:, k].sum()
        best = max(best, float(frequencies[min(np.searchsorted(cumulative, fraction), len(frequencies) - 1)]))
    resolution = float(frequencies[1] - frequencies[0])
    return max(best, 2.0 * resolution)


def butterworth(rate: float, cutoff: float, order: int = 4) -> np.ndarray:
    """Second-order sections of the low-pass filter (applied forwards and backwards)."""
    from scipy.signal import butter

    return butter(order, cutoff, fs=rate, output="sos")


def _grid(recording: TorqueRecording, start: int, stop: int, step: float, resample: bool):
    """(times, positions, torques) of one piece on a uniform grid."""
    times = recording.times[start:stop]
    q, tau = recording.positions[start:stop], recording.torques[start:stop]
    if not resample or len(times) < 4:
        return times, q, tau
    from scipy.interpolate import CubicSpline

    grid = times[0] + step * np.arange(int(np.floor((times[-1] - times[0]) / step + 1e-9)) + 1)
    positions = CubicSpline(times, q, axis=0)(grid)
    torques = np.stack([np.interp(grid, times, tau[:, k]) for k in range(tau.shape[1])], axis=1)
    return grid, positions, torques


def _filtered(q: np.ndarray, tau: np.ndarray, rate: float, cutoff: float, order: int):
    """Filtered positions, their first and second derivatives, and filtered torques (NaN columns kept)."""
    qf = lowpass(q, rate, cutoff, order)
    step = 1.0 / rate
    qd = np.gradient(qf, step, axis=0)
    qdd = np.gradient(qd, step, axis=0)
    tauf = np.full_like(tau, np.nan)
    measured = ~np.isnan(tau).any(axis=0)
    if measured.any():
        tauf[:, measured] = lowpass(tau[:, measured], rate, cutoff, order)
    return qf, qd, qdd, tauf


def lowpass(values: np.ndarray, rate: float, cutoff: float, order: int = 4) -> np.ndarray:
    """``values`` (N, ...) through the zero-phase low-pass along time (odd extension of three cut-off periods)."""
    from scipy.signal import sosfiltfilt

    return sosfiltfilt(butterworth(rate, cutoff, order), values, axis=0,
                       padlen=min(len(values) - 1, int(3 * rate / cutoff)))


def _at_recorded(recording: TorqueRecording, grid: np.ndarray, q, qd, qdd, tauf, edge: int) -> Motion:
    """The filtered motion at the recorded instants inside the piece (its ends left out), with the raw torques
    (and the filtered ones, interpolated)."""
    inside = (recording.times >= grid[edge]) & (recording.times <= grid[len(grid) - 1 - edge])
    times = recording.times[inside]
    if len(times) == len(grid) - 2 * edge and np.array_equal(times, grid[edge:len(grid) - edge]):
        pick = slice(edge, len(grid) - edge)
        motion = q[pick], qd[pick], qdd[pick]
        filtered = tauf[pick]
    else:
        from scipy.interpolate import CubicSpline

        motion = tuple(CubicSpline(grid, values, axis=0)(times) for values in (q, qd, qdd))
        filtered = np.stack([np.interp(times, grid, tauf[:, k]) for k in range(tauf.shape[1])], axis=1)
    model = None if recording.model_torques is None else recording.model_torques[inside]
    return Motion(times, *motion, recording.torques[inside], recording.lines[inside], model, filtered)


def _joined(parts: list[Motion]) -> Motion:
    if len(parts) == 1:
        return parts[0]

    def cat(name):
        values = [getattr(p, name) for p in parts]
        return None if any(v is None for v in values) else np.concatenate(values)

    return Motion(cat("times"), cat("q"), cat("qd"), cat("qdd"), cat("torques"), cat("lines"), cat("model_torques"),
                  cat("filtered_torques"))
