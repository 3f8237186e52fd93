"""A layout of N LEDs on the ceiling's mounting grid that beats the regular grid of the same N.

**Mounting** (:class:`Mounting`): LEDs hang at the ceiling height (:attr:`vlcsim.plan.room.Room.
mount_z_m`), on the sites of a square grid of ``grid_step_m`` through the room's centre (0.1 m
by default: pendants or tracks; ``--mount-grid 0.6`` for a tile grid) at least ``margin_m``
from the walls; one LED per site.

**Objective** (:data:`OBJECTIVES`): ``"coverage"`` maximises the coverage at the target error
(the worst camera's share of sampled poses with a predicted error ≤ ``target_error_m``), ties
broken by the lower p90 error; ``"p90"`` minimises the worst camera's p90 error (poses without a
fix count as an infinite error, so while more than 10% have none the share without a fix is
minimised), ties broken by coverage.

**Optimiser: stretched grids, then coordinate descent on the sites** (:func:`optimise`), from
the regular grid snapped to the sites. First the regular grid's outer rows and columns are moved
towards the walls (:func:`lattice`, :data:`INSETS`: a regular grid leaves the corners half a cell
from any LED, where they fail first), keeping the best that beats the grid. Then each pass visits
the LEDs in a seeded random order; each LED tries every free site within two grid steps and takes
the best one if it improves the objective; after a move the channels are re-assigned
(:func:`vlcsim.plan.channels.assign_channels` on the new co-visibility) and the move is kept with
whichever channels score better. A change is taken only when it beats the current layout by more
than ``z`` (default 2) standard errors of the paired per-pose difference (:func:`improves`; the
layouts are scored on the same poses): the winner among many candidates on a finite pose sample
is otherwise mostly that sample's luck, and does not hold on another draw of the poses. Passes repeat until
none improves or ``max_evaluations`` is spent. Why this one: the sites are discrete (a ceiling
grid), so there is no gradient, and the model is piecewise constant in the positions (decode
thresholds, the frame's edge, ambiguity), so neither gradients through Dr.Jit nor CMA-ES's
continuous steps help (CMA-ES would also spend ~4 + 3 ln(2N) evaluations per generation on
a 2N-dimensional search that must be snapped to the grid). Moving one LED changes the map only
near it, so single-LED moves are the natural neighbourhood, and the descent is monotone: the
result is never worse than its start on the optimised poses. It is run on a coarse pose sample
(the ``optimise_*`` settings) and judged, beside the regular grid, on the full one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vlcsim.errors import ParameterError, check_choice, check_int, check_range
from vlcsim.plan.channels import assign_channels
from vlcsim.plan.model import Model, Poses, evaluate
from vlcsim.plan.room import Room, regular_grid

OBJECTIVES = ("coverage", "p90")
#: Insets of the stretched grids tried first (1 = the regular grid, 0 = outer LEDs on the walls).
INSETS = (0.8, 0.6, 0.4)
#: Error (m) that stands for "no fix" in the p90 objective's comparisons.
NO_FIX_ERROR_M = 1e3


@dataclass(frozen=True)
class Mounting:
    """Mounting constraints: sites on a ``grid_step_m`` square grid, ``margin_m`` from the walls."""

    grid_step_m: float = 0.1
    margin_m: float = 0.3

    def __post_init__(self):
        check_range("mount_grid_m", self.grid_step_m, 0.05, 10.0, unit="m")
        check_range("mount_margin_m", self.margin_m, 0.0, 10.0, unit="m")

    def sites(self, room: Room) -> np.ndarray:
        """``(M, 3)`` mounting sites (m): the room's centre and every ``grid_step_m`` from it
        along each axis, at least ``margin_m`` from the walls."""
        axes = []
        for side in (room.length_m, room.width_m):
            k = max(int(math.floor((side / 2 - self.margin_m) / self.grid_step_m + 1e-9)), 0)
            axes.append(side / 2 + self.grid_step_m * np.arange(-k, k + 1))
        gx, gy = np.meshgrid(*axes, indexing="ij")
        return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, room.mount_z_m)], axis=1)

    def to_dict(self) -> dict:
        return {"grid_step_m": self.grid_step_m, "margin_m": self.margin_m}


def snap(positions_m, sites: np.ndarray) -> np.ndarray:
    """Site index of each position: the nearest free site, positions taken in order."""
    free = np.ones(len(sites), bool)
    out = []
    for p in np.asarray(positions_m, float):
        d = np.hypot(*(sites[:, :2] - p[:2]).T)
        d[~free] = np.inf
        k = int(np.argmin(d))
        free[k] = False
        out.append(k)
    return np.array(out, int)


def objective_key(summary: dict, objective: str) -> tuple:
    """A sort key of an evaluation's summary, larger is better (see the module doc)."""
    per = summary["per_camera"].values()
    p90 = summary["p90_position_error_m"]
    if not math.isfinite(p90):
        p90 = NO_FIX_ERROR_M * (1 + max(1 - v["fix_fraction"] for v in per))
    cover = summary["coverage_fraction"]
    return (cover, -p90) if objective == "coverage" else (-p90, cover)


def improves(new, old, objective: str, *, z: float) -> bool:
    """Whether evaluation ``new`` beats ``old`` on the objective, and, for ``"coverage"``, by more
    than ``z`` standard errors of the paired per-pose difference on the camera that is worst in
    ``new`` (both evaluated on the same poses: common random numbers)."""
    if objective_key(new.summary, objective) <= objective_key(old.summary, objective):
        return False
    if objective != "coverage" or z <= 0:
        return True
    per = new.summary["per_camera"]
    worst = min(per, key=lambda k: per[k]["coverage_fraction"])
    t = new.target_error_m
    d = ((new.maps[worst].error_m <= t).astype(float) - (old.maps[worst].error_m <= t)).ravel()
    spread = d.std(ddof=1) if d.size > 1 else 0.0
    return bool(d.mean() > z * spread / math.sqrt(d.size))


def lattice(room: Room, count: int, inset: float) -> np.ndarray:
    """The regular grid of ``count`` LEDs (:func:`vlcsim.plan.room.regular_grid`) with its outer
    rows and columns moved towards the walls: ``inset`` = 1 is the regular grid (half a cell from
    the walls), 0 puts them on the walls; the rows and columns between stay evenly spaced."""
    grid = regular_grid(room, count)
    out = grid.copy()
    for axis, side in ((0, room.length_m), (1, room.width_m)):
        values = np.unique(grid[:, axis])
        n = len(values)
        cell = side / n
        edge = inset * cell / 2
        new = np.array([side / 2]) if n == 1 else edge + np.arange(n) * (side - 2 * edge) / (n - 1)
        out[:, axis] = new[np.searchsorted(values, grid[:, axis])]
    return out


def plan_layout(model: Model, poses: Poses, positions_m, channels_hz, *, target_error_m: float,
                channel_of=None):
    """``(frequencies per LED (N,), channel_of (N,), Evaluation)``: the channels assigned from
    the layout's co-visibility (or ``channel_of`` as given), and the evaluation with them."""
    pos = np.asarray(positions_m, float)
    c = len(channels_hz)
    if channel_of is None:
        first = evaluate(model, poses, pos, [channels_hz[i % c] for i in range(len(pos))],
                         target_error_m=target_error_m)
        channel_of = assign_channels(first.covisibility, c)
    freqs = [float(channels_hz[k]) for k in channel_of]
    return freqs, np.asarray(channel_of), evaluate(model, poses, pos, freqs,
                                                   target_error_m=target_error_m)


@dataclass(frozen=True)
class OptimiseResult:
    """The optimised layout (site indices and positions, m), its channel of each LED, the
    objective's key at the start and the end (on the optimised poses), the evaluations spent
    and the accepted moves ``[(evaluation, led, from_site, to_site, key), …]``."""

    sites: np.ndarray
    site_index: np.ndarray
    positions_m: np.ndarray
    channel_of: np.ndarray
    start_key: tuple
    key: tuple
    evaluations: int
    moves: list = field(default_factory=list)


def optimise(model: Model, poses: Poses, count: int, channels_hz, *, mounting: Mounting,
             objective: str = "coverage", target_error_m: float, max_evaluations: int = 600,
             radius_steps: int = 2, seed: int = 0, z: float = 2.0, progress=None
             ) -> OptimiseResult:
    """Coordinate descent over the mounting sites for ``count`` LEDs (see the module doc)."""
    check_choice("objective", objective, OBJECTIVES)
    count = check_int("leds", count, 1, 1000)
    budget = check_int("max_evaluations", max_evaluations, 0)
    sites = mounting.sites(model.room)
    if count > len(sites):
        raise ParameterError("leds", count, f"at most the {len(sites)} mounting sites of a "
                             f"{mounting.grid_step_m:g} m grid {mounting.margin_m:g} m from the "
                             "walls")
    index = snap(regular_grid(model.room, count), sites)
    _, channel_of, ev = plan_layout(model, poses, sites[index], channels_hz,
                                    target_error_m=target_error_m)
    start = objective_key(ev.summary, objective)
    spent, moves = 2, []
    # stage 1: the regular grid stretched towards the walls (its outer rows and columns inset
    # by a fraction of half a cell), the best one that beats the grid
    for inset in INSETS:
        if spent + 2 > budget:
            break
        trial = snap(lattice(model.room, count, inset), sites)
        _, tch, tev = plan_layout(model, poses, sites[trial], channels_hz,
                                  target_error_m=target_error_m)
        spent += 2
        if improves(tev, ev, objective, z=z):
            index, channel_of, ev = trial, tch, tev
            moves.append((spent, -1, -1, -1, objective_key(ev.summary, objective)))
            if progress is not None:
                progress(f"  stretched grid (inset {inset:g}): objective "
                         f"{moves[-1][4][0]:.4f}, {moves[-1][4][1]:.4f}")
    key = objective_key(ev.summary, objective)
    rng = np.random.default_rng([int(seed), 7])
    reach = radius_steps * mounting.grid_step_m * (1 + 1e-6) * math.sqrt(2)
    improved = True
    while improved and spent < budget:
        improved = False
        for led in rng.permutation(count):
            if spent >= budget:
                break
            here = sites[index[led], :2]
            taken = set(index.tolist())
            near = [k for k in np.flatnonzero(np.hypot(*(sites[:, :2] - here).T) <= reach)
                    if k not in taken]
            best_k, best_key, best_ev = None, key, None
            for k in near:
                if spent >= budget:
                    break
                trial = index.copy()
                trial[led] = k
                _, _, tev = plan_layout(model, poses, sites[trial], channels_hz,
                                        target_error_m=target_error_m, channel_of=channel_of)
                spent += 1
                tkey = objective_key(tev.summary, objective)
                if tkey > best_key:
                    best_k, best_key, best_ev = k, tkey, tev
            if best_k is None or not improves(best_ev, ev, objective, z=z):
                continue
            trial = index.copy()
            trial[led] = best_k
            _, new_channels, rev = plan_layout(model, poses, sites[trial], channels_hz,
                                               target_error_m=target_error_m)
            spent += 2
            rkey = objective_key(rev.summary, objective)
            if rkey > best_key:
                channel_of, best_key, best_ev = new_channels, rkey, rev
            moves.append((spent, int(led), int(index[led]), int(best_k), best_key))
            if progress is not None:
                progress(f"  move {len(moves)}: LED {led} to ({sites[best_k, 0]:.2f}, "
                         f"{sites[best_k, 1]:.2f}) m, objective {best_key[0]:.4f}, "
                         f"{best_key[1]:.4f} ({spent} evaluations)")
            index, key, ev, improved = trial, best_key, best_ev, True
    return OptimiseResult(sites=sites, site_index=index, positions_m=sites[index],
                          channel_of=np.asarray(channel_of), start_key=start, key=key,
                          evaluations=spent, moves=moves)

