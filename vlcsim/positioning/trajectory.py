"""Reading trajectory files: TUM (``timestamp tx ty tz qx qy qz qw``, spaces, seconds) or EuRoC
(``timestamp[ns],px,py,pz,qw,qx,qy,qz``, commas, nanoseconds), ``#`` comment lines skipped.

:func:`read_trajectory_rows` checks everything before a spline sees it, each problem a one-line
:class:`~vlcsim.errors.ParameterError` naming the file and, where it is one line's, the line: a
regular text file within ``MAX_INPUT_BYTES["trajectory"]`` (:func:`vlcsim.io.read_input_text`:
no FIFO, device or binary content), rows of one length with finite numbers, at least 4 poses,
times within :data:`MAX_TIME_S` of zero that increase by at least :data:`MIN_INTERVAL_S` over a
span of at most :data:`MAX_SPAN_S`, positions within :data:`MAX_COORDINATE_M` and unit
quaternions (norm within :data:`QUATERNION_NORM_TOLERANCE` of 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vlcsim.errors import ParameterError

#: Largest |timestamp| (s; a EuRoC file's nanoseconds divided by 10⁹): Unix time of year 2286.
MAX_TIME_S = 1e10
#: Longest span (s) of a trajectory (11.6 days) and the shortest step between two poses (s).
MAX_SPAN_S = 1e6
MIN_INTERVAL_S = 1e-6
#: Largest |coordinate| (m) of a position.
MAX_COORDINATE_M = 1e6
#: A quaternion's norm must lie within this of 1 (it is normalised then).
QUATERNION_NORM_TOLERANCE = 0.1
FORMATS = ("TUM 'timestamp tx ty tz qx qy qz qw' or EuRoC 'timestamp[ns],px,py,pz,qw,qx,qy,qz' "
           "rows")


@dataclass(frozen=True)
class TrajectoryRows:
    """Checked poses of a trajectory file: times (s, from the first pose), positions (m, N×3),
    unit quaternions (N×4, scalar last: SciPy's ``Rotation.from_quat`` order) and the format."""

    t_s: np.ndarray
    position_m: np.ndarray
    quaternion_xyzw: np.ndarray
    euroc: bool


def read_trajectory_rows(path, *, name: str = "trajectory") -> TrajectoryRows:
    """The checked poses of a TUM or EuRoC file (see the module doc); ``name`` names the
    parameter in errors."""
    from vlcsim.io import read_input_text

    text = read_input_text(path, kind="trajectory", name=name)
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1)
             if line.strip() and not line.lstrip().startswith("#")]
    if len(lines) < 4:
        raise ParameterError(name, str(path), f"{FORMATS} (at least 4; found {len(lines)})")
    euroc = "," in lines[0][1]
    rows = []
    for n, line in lines:
        try:
            row = [float(v) for v in (line.split(",") if euroc else line.split())]
        except ValueError:
            raise ParameterError(name, f"{path}:{n}", f"{FORMATS} of numbers (line {n}: "
                                 f"{line.strip()[:40]!r})") from None
        if len(row) < 8 or (rows and len(row) != len(rows[0])):
            raise ParameterError(name, f"{path}:{n}", f"{FORMATS}, each of the same length "
                                 f"(line {n} has {len(row)} values)")
        if not all(np.isfinite(row)):
            raise ParameterError(name, f"{path}:{n}", f"finite numbers (line {n}: "
                                 f"{line.strip()[:40]!r})")
        rows.append(row)
    data = np.array(rows)
    if euroc:
        t, pos, quat = data[:, 0] * 1e-9, data[:, 1:4], data[:, [5, 6, 7, 4]]
    else:
        t, pos, quat = data[:, 0], data[:, 1:4], data[:, 4:8]
    line_of = [n for n, _ in lines]
    worst = int(np.argmax(np.abs(t)))
    if abs(t[worst]) > MAX_TIME_S:
        raise ParameterError(name, f"{path}:{line_of[worst]}",
                             f"timestamps |t| <= {MAX_TIME_S:g} s (line {line_of[worst]} says "
                             f"{t[worst]:g} s)")
    rel = t - t[0]
    steps = np.diff(rel)
    if np.any(steps < MIN_INTERVAL_S):
        k = int(np.argmin(steps))
        raise ParameterError(name, f"{path}:{line_of[k + 1]}",
                             f"timestamps increasing by at least {MIN_INTERVAL_S:g} s (line "
                             f"{line_of[k + 1]} is {steps[k]:g} s after the one before)")
    if rel[-1] > MAX_SPAN_S:
        raise ParameterError(name, str(path), f"timestamps spanning at most {MAX_SPAN_S:g} s "
                             f"(it spans {rel[-1]:g} s)")
    far = np.abs(pos).max(axis=1)
    if np.any(far > MAX_COORDINATE_M):
        k = int(np.argmax(far))
        raise ParameterError(name, f"{path}:{line_of[k]}",
                             f"positions within ±{MAX_COORDINATE_M:g} m (line {line_of[k]})")
    norm = np.linalg.norm(quat, axis=1)
    off = np.abs(norm - 1)
    if np.any(off > QUATERNION_NORM_TOLERANCE):
        k = int(np.argmax(off))
        raise ParameterError(name, f"{path}:{line_of[k]}",
                             f"a unit quaternion (norm 1 ± {QUATERNION_NORM_TOLERANCE:g}; line "
                             f"{line_of[k]} has norm {norm[k]:.3g})")
    return TrajectoryRows(rel, pos, quat / norm[:, None], euroc)
