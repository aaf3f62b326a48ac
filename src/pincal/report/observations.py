"""Residuals of angle and image rows in their own units: arc seconds for bearings, pixels for images.

The position tables of the report carry every kind to metres (a bearing's
error at its target's range, a pixel's at its point's depth); these say what
the instrument itself saw, per session, nominal (best placements) and
calibrated.
"""

from __future__ import annotations

import numpy as np

from pincal.io.units import ARCSEC
from pincal.measurements import is_kind


def _own(model, result, phi: np.ndarray):
    """The model itself and its session's parametrisation and parameters."""
    inner = getattr(model, "model", model)
    view = getattr(model, "view", None)
    return inner, (view.param, view.local(phi)) if view is not None else (result.param, phi)


def observation_errors(result, phi: np.ndarray | None = None) -> list[tuple[str, str, str, np.ndarray]]:
    """(session, kind, unit, (R, 2) errors in that unit) of every bearing and image model at ``phi``."""
    phi = result.phi if phi is None else phi
    out = []
    for model in result.problem.measurements:
        inner, (param, local) = _own(model, result, phi)
        if is_kind(inner, "Bearings"):
            out.append((model.session, "bearings", "arcsec", inner.angle_errors(param, local) / ARCSEC))
        elif is_kind(inner, "ImagePoints"):
            out.append((model.session, "images", "px", inner.pixel_errors(param, local)))
    return out


def observations_section(result) -> list[dict]:
    """Per bearing or image model: its session, kind, unit, count and RMS per coordinate before and after."""
    before = observation_errors(result, result.stages[0].solver.phi)
    out = []
    for (session, kind, unit, errors), (_, _, _, nominal) in zip(observation_errors(result), before):
        inner = next(getattr(m, "model", m) for m in result.problem.measurements if m.session == session
                     and is_kind(getattr(m, "model", m), "Bearings" if kind == "bearings" else "ImagePoints"))
        stated = inner.sigma / ARCSEC if kind == "bearings" else inner.sigma
        out.append({
            "session": session, "kind": kind, "unit": unit, "count": int(errors.shape[0]),
            "rms_before": _rms(nominal), "rms_after": _rms(errors),
            "max_after": float(np.abs(errors).max()) if errors.size else 0.0,
            "stated_noise": float(stated), "estimated_noise": float(stated * result.noise),
        })
    return out


def observation_lines(report: dict) -> list[str]:
    """Summary lines: RMS per coordinate before and after, per bearing or image session; estimated cameras."""
    from pincal.report.cameras import camera_lines

    lines = []
    for item in report.get("observations", []):
        what = "sightings" if item["kind"] == "bearings" else "image points"
        name = f" {item['session']}" if item["session"] else ""
        lines.append(f"  {item['kind']}{name}: {item['count']} {what}, RMS per coordinate {item['rms_before']:.3g} -> "
                     f"{item['rms_after']:.3g} {item['unit']} (noise estimated {item['estimated_noise']:.3g})")
    return lines + camera_lines(report)


def noise_unit(model) -> tuple[str, float]:
    """The unit a model's noise is told in, and the size of one of it in the model's own units."""
    inner = getattr(model, "model", model)
    if is_kind(inner, "Bearings"):
        return "arcsec per angle", ARCSEC
    if is_kind(inner, "ImagePoints"):
        return "px per coordinate", 1.0
    return "mm per coordinate", 1e-3


def _rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(errors**2))) if errors.size else 0.0


def observation_residuals(result):
    """A figure: each bearing / image session's calibrated residuals, one panel per session (arcsec or px)."""
    from pincal.report.figure_style import new_figure

    rows = observation_errors(result)
    figure = new_figure(min(4.2 * len(rows), 12.0), 3.8)
    axes = figure.subplots(1, len(rows), squeeze=False)
    for axis, (session, kind, unit, errors) in zip(axes[0], rows):
        labels = ("Hz", "V") if kind == "bearings" else ("u", "v")
        axis.scatter(errors[:, 0], errors[:, 1], s=4, alpha=0.5)
        limit = max(float(np.abs(errors).max()) if errors.size else 1.0, 1e-12) * 1.1
        axis.set_xlim(-limit, limit)
        axis.set_ylim(-limit, limit)
        axis.set_aspect("equal")
        axis.set_xlabel(f"{labels[0]} error [{unit}]")
        axis.set_ylabel(f"{labels[1]} error [{unit}]")
        axis.set_title(f"{kind} {session}".strip() + f": RMS {_rms(errors):.3g} {unit}", fontsize=9)
        axis.grid(alpha=0.3)
    return figure


def metric_noise(result, sigma: float) -> tuple[float, int] | None:
    """For a first model of bearings or images: its noise ``sigma`` (its own unit) carried to metres at its
    targets' mean range or depth, and the dimensions of its position errors (2: across the line of sight).
    None for other kinds (their noise is already per coordinate in metres)."""
    model = result.problem.measurements[0]
    inner, (param, local) = _own(model, result, result.phi)
    if is_kind(inner, "Bearings"):
        return sigma * float(np.linalg.norm(inner.targets(param, local)[inner.seen], axis=1).mean()), 2
    if is_kind(inner, "ImagePoints"):
        depth = float(inner.in_camera(param, local)[inner.seen][:, 2].mean())
        return sigma * depth / np.sqrt(inner.camera.fx * inner.camera.fy), 2
    return None
