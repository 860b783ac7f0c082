"""Velocity files vs. the derivative of the positions, and the data's real frame rate.

Every motion folder is played at 50 Hz. Velocities stored with the data (``joint_vel``,
``body_lin_vel``, ``body_ang_vel``) are per second, so they reveal the rate the data was made at:
with ``d`` the per-frame difference of the positions (the stack's filtered or plain central
differences, in units per frame), ``velocity ≈ fps_true · d``. A least-squares fit of that factor
per velocity array estimates ``fps_true``; when the arrays agree on a rate other than 50 Hz the
motion was made at that rate and labelled 50 Hz (``fps_mismatch``). An array that does not follow
the derivative at the agreed rate gets ``joint_vel_mismatch`` / ``body_vel_mismatch``.

Units: rad, m, s; rates in Hz; frames are 0-based row indexes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from motionref import quat
from motionref.findings import Finding, format_frames
from motionref.motion import FPS
from motionref.robot import g1
from motionref.robot.kinematics import angular_velocity, finite_difference, gaussian_smooth
from motionref.validate.check_findings import frame_segments, summary_finding

COMMON_RATES = (24.0, 25.0, 30.0, 48.0, 50.0, 60.0, 100.0, 120.0, 200.0, 240.0)
"""Capture / simulation rates (Hz) an estimate is snapped to when within 4 %."""

MIN_FIT_R2 = 0.9
"""A velocity array "follows the derivative" when ``v ≈ k·d`` explains this share of its energy."""

PLAUSIBLE_RATES = (5.0, 1000.0)
"""Frame-rate estimates (Hz) outside this range mean a unit / scale mistake, not a frame rate."""

MIN_MOTION = 0.02
"""Per-frame RMS of the derivative at 50 Hz (units/s, see `RateFit.motion`) below which a source
carries no frame-rate information."""

EDGE_FRAMES = 10
"""Frames at each end left out of the fit (one-sided differences and filter edges differ most)."""


@dataclass(frozen=True)
class VelocityOptions:
    """How `check_velocities` judges the velocity files."""

    nominal_fps: float = FPS
    """Hz: the rate the data is labelled with (the format: 50 Hz)."""
    rate_tolerance: float = 0.1
    """Relative deviation of the estimated rate from ``nominal_fps`` that counts as a mismatch
    (also how close two arrays' rates must be to agree)."""
    max_findings: int = 10
    """Local (per joint / body stretch) findings per velocity array before the rest are summarized."""


@dataclass(frozen=True)
class VelocityTolerance:
    """Per-element agreement of a velocity with ``rate · d``: ``|error| <= absolute + relative·|rate·d|``."""

    absolute: float
    relative: float = 0.25


JOINT_TOLERANCE = VelocityTolerance(0.5)  # rad/s
LINEAR_TOLERANCE = VelocityTolerance(0.15)  # m/s
ANGULAR_TOLERANCE = VelocityTolerance(0.5)  # rad/s


@dataclass(frozen=True)
class RateFit:
    """Least-squares fit ``velocity ≈ rate · d`` of one velocity array.

    ``rate`` (Hz), ``r2`` (share of the velocity's energy explained, 1 = exact), ``method`` of
    ``d`` that fits best, ``motion`` how much the positions move: the 90th percentile over frames
    of the per-frame RMS of the plain central difference at 50 Hz (units/s; a motion that moves
    in a tenth of its frames is informative, a few glitchy frames in a still one are not),
    ``velocity_rms`` RMS of the velocity (units/s).
    """

    source: str
    rate: float
    r2: float
    method: str
    motion: float
    velocity_rms: float

    @property
    def informative(self) -> bool:
        return self.motion >= MIN_MOTION

    @property
    def follows(self) -> bool:
        """The array is a derivative of the positions at some plausible rate."""
        return (self.informative and self.r2 >= MIN_FIT_R2
                and PLAUSIBLE_RATES[0] <= self.rate <= PLAUSIBLE_RATES[1])


@dataclass(frozen=True)
class _Source:
    name: str  # joint_vel / body_lin_vel / body_ang_vel
    code: str  # finding code
    velocity: np.ndarray  # (T, N, 3) or (T, 29)
    derivatives: dict[str, np.ndarray]  # method -> per-frame derivative, same shape
    tolerance: VelocityTolerance
    unit: str
    label: Callable[[int], str]  # element group (joint / body column) -> text
    reorder: np.ndarray | None = None  # alternative element order to try (joint_vel)


def _derivatives(values: np.ndarray) -> dict[str, np.ndarray]:
    central = finite_difference(values, 1.0)
    return {"filtered": gaussian_smooth(central), "central": central}


def _rotvec_central(body_quat: np.ndarray) -> np.ndarray:
    """Per-frame world angular velocity ``rotvec(q[f+1] conj(q[f-1])) / 2`` (one-sided at the ends).

    The centred difference other tools write (e.g. the upstream converter's input data).
    """
    q = quat.make_continuous(body_quat, axis=0)
    out = np.zeros(body_quat.shape[:-1] + (3,))
    if q.shape[0] >= 2:
        out[0] = quat.to_rotvec(quat.mul(q[1], quat.conj(q[0])))
        out[-1] = quat.to_rotvec(quat.mul(q[-1], quat.conj(q[-2])))
    if q.shape[0] >= 3:
        out[1:-1] = quat.to_rotvec(quat.mul(q[2:], quat.conj(q[:-2]))) / 2.0
    return out


def _angular_derivatives(body_quat: np.ndarray) -> dict[str, np.ndarray]:
    """Per-frame angular velocities of (T, B, 4) quaternions: the stack's (filtered, and without
    the Gaussian) on the data as stored and made sign-continuous, and the centred rotation vector."""
    out: dict[str, np.ndarray] = {}
    continuous = quat.make_continuous(body_quat, axis=0)
    for variant, q in (("", body_quat), ("continuous ", continuous)):
        if variant and np.array_equal(q, body_quat):
            continue
        for method in ("filtered", "central"):
            out[variant + method] = angular_velocity(q, method, 1.0)  # type: ignore[arg-type]
    central = _rotvec_central(body_quat)
    out["centred rotvec"] = central
    out["filtered centred rotvec"] = gaussian_smooth(central)
    return out


def _fit_window(frames: int) -> slice:
    return slice(EDGE_FRAMES, frames - EDGE_FRAMES) if frames > 4 * EDGE_FRAMES else slice(None)


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    # not np.dot / @: OpenBLAS threads make those 1000x slower on a loaded 2-core machine
    return float(np.add.reduce(a * b))


def _fit(v: np.ndarray, d: np.ndarray) -> tuple[float, float]:
    """Least-squares ``rate`` of ``v ≈ rate · d`` (flattened) and the share ``r2`` of v's energy it explains."""
    v, d = v.ravel(), d.ravel()
    dd, energy = _dot(d, d), _dot(v, v)
    rate = _dot(v, d) / dd if dd > 0 else 0.0
    residual = v - rate * d
    return rate, (1.0 - _dot(residual, residual) / energy if energy > 0 else 0.0)


def fit_rate(name: str, velocity: np.ndarray, derivatives: dict[str, np.ndarray]) -> RateFit:
    """Fit ``velocity ≈ rate · d`` for each derivative method; the best fit (highest r2).

    The fit is trimmed: frames whose residual is far above the typical one (local glitches:
    a spike, an edited stretch) are left out, so that they do not hide the overall scale; they
    are at most half the frames. Local disagreements are reported separately.
    """
    window = _fit_window(velocity.shape[0])
    v_all = velocity[window].reshape(velocity[window].shape[0], -1)
    v_rms = float(np.sqrt(np.mean(v_all**2))) if v_all.size else 0.0
    plain = derivatives.get("central", next(iter(derivatives.values())))[window].reshape(v_all.shape)
    per_frame = np.sqrt(np.mean(plain**2, axis=1)) * FPS
    motion = float(np.percentile(per_frame, 90)) if per_frame.size else 0.0
    best: RateFit | None = None
    for method, d_full in derivatives.items():
        d_all = d_full[window].reshape(v_all.shape)
        keep = np.ones(v_all.shape[0], dtype=bool)
        rate, r2 = _fit(v_all, d_all)
        for _ in range(3):
            residual = np.sqrt(np.mean((v_all - rate * d_all) ** 2, axis=1))
            inliers = residual <= max(3.0 * float(np.median(residual)), 0.1 * v_rms, 1e-9)
            if inliers.sum() < 0.5 * len(inliers) or np.array_equal(inliers, keep):
                break
            keep = inliers
            rate, r2 = _fit(v_all[keep], d_all[keep])
        fit = RateFit(name, rate, r2, method, motion, v_rms)
        if best is None or fit.r2 > best.r2:
            best = fit
    assert best is not None
    return best


def snap_rate(rate: float) -> float:
    """``rate`` (Hz) snapped to a common capture rate within 4 %, else rounded to 1 Hz."""
    for common in COMMON_RATES:
        if abs(rate / common - 1.0) <= 0.04:
            return common
    return float(round(rate))


def _consensus(fits: list[RateFit], tolerance: float) -> float | None:
    """The rate (Hz) most following sources agree on (ties prefer 50 Hz); None without any."""
    rates = [f.rate for f in fits if f.follows]
    if not rates:
        return None
    groups = []
    for r in rates:
        members = [x for x in rates if abs(x / r - 1.0) <= tolerance]
        groups.append((len(members), any(abs(x / FPS - 1.0) <= tolerance for x in members), float(np.median(members))))
    groups.sort(key=lambda g: (g[0], g[1]), reverse=True)
    return groups[0][2]


def _sources(
    joint_pos: np.ndarray | None, joint_vel: np.ndarray | None,
    body_pos: np.ndarray | None, body_lin_vel: np.ndarray | None,
    body_quat: np.ndarray | None, body_ang_vel: np.ndarray | None,
    indexes: list[int] | None,
) -> list[_Source]:
    def body_label(c: int) -> str:
        if indexes is not None and c < len(indexes) and 0 <= indexes[c] < g1.NUM_BODIES:
            return f"column group {c} ({g1.BODY_NAMES[indexes[c]]})"
        return f"column group {c}"

    sources = []
    if joint_pos is not None and joint_vel is not None and joint_pos.shape == joint_vel.shape:
        sources.append(_Source(
            "joint_vel", "joint_vel_mismatch", joint_vel, _derivatives(joint_pos), JOINT_TOLERANCE, "rad/s",
            lambda j: g1.JOINT_NAMES_ISAACLAB[j] if joint_vel.shape[1] == g1.NUM_JOINTS else f"column {j}",
            g1.MUJOCO_TO_ISAACLAB if joint_vel.shape[1] == g1.NUM_JOINTS else None,
        ))
    if body_pos is not None and body_lin_vel is not None and body_pos.shape == body_lin_vel.shape:
        sources.append(_Source("body_lin_vel", "body_vel_mismatch", body_lin_vel, _derivatives(body_pos),
                               LINEAR_TOLERANCE, "m/s", body_label))
    if body_quat is not None and body_ang_vel is not None and body_quat.shape[:2] == body_ang_vel.shape[:2]:
        sources.append(_Source("body_ang_vel", "body_vel_mismatch", body_ang_vel,
                               _angular_derivatives(body_quat), ANGULAR_TOLERANCE, "rad/s", body_label))
    return [s for s in sources if s.velocity.shape[0] >= 3]


def check_velocities(
    joint_pos: np.ndarray | None = None,
    joint_vel: np.ndarray | None = None,
    body_pos: np.ndarray | None = None,
    body_lin_vel: np.ndarray | None = None,
    body_quat: np.ndarray | None = None,
    body_ang_vel: np.ndarray | None = None,
    indexes: list[int] | None = None,
    options: VelocityOptions | None = None,
) -> list[Finding]:
    """``fps_mismatch``, ``joint_vel_mismatch`` and ``body_vel_mismatch`` findings.

    Arrays as in `Motion` ((T, 29) joints in rad / rad/s; (T, B, 3) positions in m, velocities
    in m/s and rad/s; (T, Bq, 4) quaternions w, x, y, z); any may be None. ``indexes``: the
    IsaacLab body of each body column group (for the messages). ``options``: the labelled rate,
    the rate tolerance and the findings cap (default `VelocityOptions()`).
    """
    options = VelocityOptions() if options is None else options
    nominal_fps, rate_tolerance, max_findings = options.nominal_fps, options.rate_tolerance, options.max_findings
    sources = _sources(joint_pos, joint_vel, body_pos, body_lin_vel, body_quat, body_ang_vel, indexes)
    if not sources:
        return []
    frames = sources[0].velocity.shape[0]
    fits = {s.name: fit_rate(s.name, s.velocity, s.derivatives) for s in sources}
    findings: list[Finding] = []
    agreed = _consensus(list(fits.values()), rate_tolerance)
    rate = nominal_fps if agreed is None else agreed
    if agreed is not None and abs(agreed / nominal_fps - 1.0) > rate_tolerance:
        findings.append(_fps_finding(agreed, nominal_fps, fits, rate_tolerance, frames))
    for source in sources:
        fit = fits[source.name]
        agrees = fit.follows and abs(fit.rate / rate - 1.0) <= rate_tolerance
        if fit.informative and not agrees:
            findings.append(_source_finding(source, fit, rate, frames))
        else:
            findings.extend(_local_findings(source, rate, max_findings))
    return findings


def _fps_finding(
    rate: float, nominal: float, fits: dict[str, RateFit], tolerance: float, frames: int,
) -> Finding:
    about = snap_rate(rate)
    agreeing = [f for f in fits.values() if f.follows and abs(f.rate / rate - 1.0) <= tolerance]
    evidence = ", ".join(
        f"{f.source} = {f.rate / nominal:.3f} x d/dt at {nominal:g} Hz ({f.rate:.1f} Hz)" for f in agreeing
    )
    speed = nominal / rate
    message = (
        f"the data's real frame rate is about {about:g} Hz, not {nominal:g} Hz: its velocities "
        f"match the derivative of its positions at {rate:.1f} Hz ({evidence}). It was probably made "
        f"at {about:g} Hz and labelled {nominal:g} Hz, so it plays {speed:.2f}x "
        f"{'too fast' if speed > 1 else 'too slow'}; resample it from {about:g} Hz to {nominal:g} Hz"
    )
    return Finding(code="fps_mismatch", severity="error", frames=(0, frames - 1), message=message,
                   value=rate, limit=nominal)


def _source_finding(source: _Source, fit: RateFit, rate: float, frames: int) -> Finding:
    """The whole array does not follow the derivative at ``rate``: say how it differs.

    ``value`` is the factor between the array and the derivative at ``rate`` (``limit`` 1) when
    the array is a scaled derivative, else the share of it a fit explains (``limit`` `MIN_FIT_R2`).
    """
    name, derivative_of = source.name, {
        "joint_vel": "joint_pos", "body_lin_vel": "body_pos", "body_ang_vel": "body_quat"}[source.name]
    factor = fit.rate / rate
    span = (0, frames - 1)
    if fit.velocity_rms < 1e-9:
        why = f"{name} is all zeros while {derivative_of} moves (RMS {fit.motion:.3f} {source.unit} at 50 Hz)"
        return Finding(code=source.code, severity="error", frames=span, message=why, value=0.0, limit=1.0)
    if fit.r2 >= MIN_FIT_R2 and fit.rate > 0:
        why = f"{name} = {factor:.3f} x d({derivative_of})/dt at {rate:g} Hz"
        if abs(factor / np.degrees(1.0) - 1.0) < 0.05:
            why += ": it looks like deg/s instead of rad/s"
        elif fit.follows:
            why += (f" (it follows the derivative at {fit.rate:.1f} Hz): computed with a different "
                    "frame rate or scale than the rest of the data")
        else:
            why += ": a unit or scale mistake"
        return Finding(code=source.code, severity="error", frames=span, message=why, value=factor, limit=1.0)
    why = (f"{name} does not follow d({derivative_of})/dt (a fit explains {max(fit.r2, 0.0) * 100:.0f} % "
           f"of it; best factor {factor:.3f} at {rate:g} Hz)")
    if source.reorder is not None:
        alt = fit_rate(name, source.velocity[:, source.reorder], source.derivatives)
        if alt.follows and abs(alt.rate / rate - 1.0) <= 0.1:
            why += (": read in MuJoCo order (q[:, MUJOCO_TO_ISAACLAB]) it matches, so joint_vel.csv "
                    "holds MuJoCo-ordered velocities")
    return Finding(code=source.code, severity="error", frames=span, message=why, value=max(fit.r2, 0.0),
                   limit=MIN_FIT_R2)


def _local_findings(source: _Source, rate: float, max_findings: int) -> list[Finding]:
    """Stretches where single joints / bodies disagree with ``rate · d`` beyond the tolerance."""
    v = source.velocity
    errors = np.stack([np.abs(v - rate * d) - source.tolerance.relative * np.abs(rate * d)
                       for d in source.derivatives.values()])
    excess = errors.min(axis=0)  # best method per element
    error = np.min(np.stack([np.abs(v - rate * d) for d in source.derivatives.values()]), axis=0)
    if excess.ndim == 3:
        excess = excess.max(axis=2)
        error = error.max(axis=2)
    bad = excess > source.tolerance.absolute
    findings: list[Finding] = []
    for column in np.flatnonzero(bad.any(axis=0)):
        for start, end in frame_segments(bad[:, column], merge_gap=5):
            peak = float(error[start : end + 1, column].max())
            findings.append(Finding(
                code=source.code, severity="warning", frames=(start, end),
                message=f"{source.name} of {source.label(int(column))} differs from the derivative of the "
                f"positions at {rate:g} Hz by up to {peak:.2f} {source.unit} at {format_frames((start, end))} "
                f"(tolerance {source.tolerance.absolute:g} {source.unit} + "
                f"{source.tolerance.relative * 100:.0f} %)",
                value=peak, limit=source.tolerance.absolute,
                subject=source.label(int(column)) if source.name == "joint_vel" else None,
            ))
    findings.sort(key=lambda f: -(f.value or 0.0))
    if len(findings) > max_findings:
        rest = findings[max_findings:]
        findings = findings[:max_findings] + [summary_finding(
            rest, source.code, f"{len(rest)} more stretches where {source.name} differs from the derivative")]
    return findings


__all__ = ["RateFit", "VelocityOptions", "check_velocities", "fit_rate", "snap_rate"]
