"""Offline loop closure for a finished gmapping run: a pose graph over its trajectory.

gmapping closes a loop only when a particle that happens to sit near the true pose
survives the resamplings; when none does, the map is left doubled and nothing
corrects it later. This is the standard graph-SLAM back end (Lu and Milios 1997;
Olson's correlative matching, ICRA 2009; the tutorial of Grisetti, Kuemmerle,
Stachniss and Burgard, IEEE ITS Magazine 2010) run once over the best particle's
trajectory, as an option of the offline replay, never inside the filter:

1. nodes: the pose at every integrated scan; sequential edges: the filter's own
   increments between them (the filter matched each scan, so they are locally good)
   and, when given, the odometry's, its systematic errors calibrated out and weighed
   by its error, both measured against the filter's trajectory
   (``calibrate_odometry``, ``odometry_noise``), its heading error then scaled
   by how well it agrees with the accepted loop edges (``odometry_scale_from_loops``,
   ``odometry_from_loops``: a walking filter makes the odometry look worse than it
   is), optionally after its turn gain and heading drift are corrected by the loop
   edges (``heading_calibration_from_loops``) or its calibration fitted again to the
   last solution (``odometry_calibration``): over a few scans the odometry is often
   the better of the two, over many the filter. Where the two
   disagree beyond chi^2 (``gate_sequential``) the filter's increment is left out:
   on the shared logs every such disagreement was the filter's jump, a scan matched
   a few degrees into the wrong place;
2. loop edges: every ``stride``-th node is matched against the scans around the
   nearest earlier node that is far along the path but near in space: a correlative
   search (coarse by branch and bound, then fine) of its neighbourhood's end points
   over a likelihood field of the other neighbourhood's end points. A match is kept
   when its mean field value over the points the other neighbourhood's scans could
   have seen reaches ``min_view_score`` (``in_view``: a place revisited facing
   another way shares only part of what each saw) and no distant offset scores
   nearly as well (``ambiguity``): a corridor, which slides, gives no edge. The
   neighbourhoods are laid out by the current estimate, or (``layout='fused'``,
   with the odometry) by each scan's pose relative to the node as the filter and
   the odometry see it, averaged by their measured errors (``fuse_poses``);
3. Gauss-Newton on SE(2) with a sparse solver (scipy), node 0 fixed; loop edges that
   stay inconsistent with the rest (chi^2 above ``chi2_max``) are removed one batch
   at a time and the graph solved again from the filter's poses;
4. the search and the solve are repeated (``rounds``): a first correction brings
   more loops inside the search window.

Units: metres and radians. Pure numpy + scipy (scipy.ndimage for the distance
transform, scipy.sparse for the solve).
"""
from dataclasses import dataclass, field
from typing import List, Optional, Sequence

import numpy as np

from ..common.geometry import compose, inverse, relative, wrap_angle
from ..common.reproducible import column, hypot_xy

__all__ = ['LoopClosureParams', 'PoseGraph', 'optimize_pose_graph', 'scan_points',
           'match_correlative', 'in_view', 'score_in_view', 'calibrate_odometry', 'odometry_noise',
           'scan_normal_information',
           'odometry_scale_from_loops', 'heading_calibration_from_loops',
           'recalibrate_heading', 'fuse_poses', 'close_loops']


@dataclass
class LoopClosureParams:
    """Parameters of the offline loop closure (defaults measured on the shared logs)."""
    window: int = 5                 # scans either side of a query node in its neighbourhood
    target_window: int = 5          # scans either side of the earlier node matched against
    stride: int = 3                 # query every stride-th node
    min_path: float = 8.0           # m of travel between two nodes before they may close a loop
    max_distance: float = 5.0       # m between the current estimates of the two nodes
    search_xy: float = 2.0          # m, half-width of the translation search
    search_theta: float = 0.21      # rad, half-width of the rotation search (12 deg)
    resolution: float = 0.05        # m, cells of the likelihood field
    sigma: float = 0.07             # m, the field's exp(-d^2 / 2 sigma^2)
    voxel: float = 0.1              # m, the query's end points are thinned to one per voxel
    subcell: bool = True            # interpolate the peak between the fine search's steps
    min_points: int = 60            # fewer query points: no match
    min_score: float = 0.55         # mean field value a match must reach (0..1)...
    # ...or, when min_view_score > 0, the mean over the query's points that the target's
    # scans could have seen (on one of their beams, short of its return + view_slack):
    # a place revisited from another side shares only part of what each saw
    min_view_score: float = 0.65    # 0: judge on all the query's points (min_score)
    view_slack: float = 0.3         # m
    ambiguity: float = 0.9          # reject when an offset farther than 3 sigma...
                                    # ...scores above ambiguity x the best
    sigma_loop_xy: float = 0.05     # m, std of a loop edge's translation
    sigma_loop_theta: float = 0.01  # rad
    sigma_seq_xy: float = 0.03      # m, std of the filter's increment between two scans
    sigma_seq_theta: float = 0.0075  # rad
    chi2_max: float = 16.3          # 3 dof, p = 0.001
    rounds: int = 3                 # search + solve, each from the last solution
    # where the filter's increment and the odometry's disagree beyond chi2_max (their
    # stds together), the filter's is left out: a scan matched into the wrong place
    gate_sequential: bool = True
    iterations: int = 20            # Gauss-Newton iterations per solve
    # the least odometry error an edge assumes (m/m, m/rad, rad/m, rad/rad): where the
    # filter's own error hides the odometry's, odometry_noise can measure ~0
    odometry_floor: tuple = (0.01, 0.0, 0.001, 0.01)
    min_odometry_nodes: int = 30    # fewer nodes: too few increments to calibrate on
    # how a node's neighbourhood of scans is laid out for matching: 'estimate' (the
    # current solution's poses, the filter's at first) or 'fused' (with the odometry:
    # each scan's pose relative to the node, the filter's and the odometry's averaged
    # by their measured errors). On the shared logs 'fused' is better with the
    # report's set and level to worse with gmapping's defaults (aces, csail, orebro;
    # docs/slam.md, session 12), so it is not the default
    layout: str = 'estimate'
    # the least std (m, rad) the fused layout gives the filter's increment: its jitter,
    # measured against the odometry (``odometry_noise``), can come out ~0 where the
    # odometry's noise hides it; the layout is then the filter's own
    filter_floor: tuple = (0.002, 0.001)
    # re-weigh the odometry's heading edges by its agreement with the loop edges (a
    # third witness: ``odometry_noise`` measures it against the filter, which can
    # walk), once at least ``min_scale_loops`` loop edges were accepted. On the shared
    # logs: precision up on 17 of 20 runs with the report's set, level with defaults;
    # worse where the odometry jitters per pose (docs/slam.md, session 13)
    odometry_from_loops: bool = True
    min_scale_loops: int = 8
    # with odometry_from_loops, what the odometry's systematic errors are fitted to
    # before it is re-weighed: 'filter' (``calibrate_odometry`` against the filter's
    # trajectory, whose walk biases it: on the shared logs its heading drift came out
    # up to 0.0008 rad/m off the reference's), 'loops' (then its turn gain and heading
    # drift corrected by the loop edges, ``heading_calibration_from_loops``) or
    # 'solution' (fitted again, each round after the first, against the last round's
    # loop-closed solution). docs/slam.md, session 14
    odometry_calibration: str = 'filter'
    # with odometry_from_loops, how the loop edges re-weigh the odometry's heading
    # stds: 'walk' (one factor for the per-metre and the per-radian parts, by the
    # likelihood of the loop edges with the walk they share, so that the edges of one
    # revisit are one witness: ``odometry_scale_by_likelihood``), 'scale' (one factor,
    # the edges' median chi^2 matched to chi^2(1)'s, each edge a witness of its own:
    # ``odometry_scale_from_loops``; the default until session 29) or 'ml' (a factor
    # for each part, by the likelihood, ``heading_noise_from_loops``). Against the
    # factor the reference's own relative headings give, on 28 runs of the shared
    # logs 'scale' was off by a median x 1.54 (up to x 3.4: a revisit matched 30
    # times sets the median), 'walk' by x 1.15 (docs/slam.md, session 29)
    loop_noise: str = 'walk'
    # where the odometry was calibrated against the filter (``calibrate_odometry``),
    # keep its turn gain and heading drift only if the first round's loop edges find
    # its headings likelier than the logged ones (``calibration_by_loops``): a lost
    # filter bends the calibration with it (docs/slam.md, session 16)
    check_calibration: bool = True
    # the filter's increment weighs in x and y as its scan's walls constrain a match:
    # the mean outer product of the end points' surface normals, its largest
    # eigenvalue 1, each eigenvalue held at this floor (``scan_normal_information``).
    # Along a corridor a scan match only keeps the motion model's guess. Over 38 runs
    # of the shared logs ATE -0.11 m in all (better on 18, worse on 13), 34 instead of
    # 31 under 0.15 m (docs/slam.md, session 30). 1: the same in every direction.
    filter_xy_floor: float = 0.2
    # each round after the first matches the loop edges it keeps again, on the last
    # solution's layout of their neighbourhoods, and keeps the new match where it
    # scores higher: the filter's poses, which the first round lays them out by, bend
    # by the filter's heading jitter (up to 5 deg over +-5 scans on orebro), and the
    # edges inherit the bend. On the shared logs the kept edges come out closer to the
    # reference on 18 of 20 drifting runs per parameter set; the report's set gains,
    # gmapping's defaults are level (docs/slam.md, session 17). The one counter-case,
    # the simulator's replay, was an unaligned metric: aligned, it is level there
    # (session 18). On by default since session 19
    rematch: bool = True
    # with rematch, each kept loop edge is also matched with its scans laid out by the
    # odometry's relative poses (calibrated as the graph uses them), and that match is
    # kept where it scores higher still: where the filter jumped and the solution kept
    # the jump's bend (orebro's last corridor, 3-5 deg over +-5 scans), the odometry's
    # local layout is straight; where the odometry jitters per pose, its layout blurs
    # the scans and mostly scores lower. On the shared logs' dumps: the report's set
    # gains (precision up on 8 of 12 drifting runs, orebro's ATE 0.374 -> 0.278 m),
    # gmapping's defaults are level. One counter-case: on orebro's bag 2 the better
    # edges loosen the odometry's re-weighed stds, fewer filter jumps are gated and
    # the solution bends (0.344 -> 0.555 m; docs/slam.md, session 19)
    rematch_odometry: bool = True
    # with odometry_from_loops, the filter's increments weighed by what the loops say
    # of the odometry: ``odometry_noise`` fits the heading walk of the odometry and the
    # filter together and gives it all to the odometry; the loops scale the odometry's
    # part down (0.3-0.6 on the shared logs' drifting bags) and the rest is the
    # filter's (``filter_heading_stds``), where ``sigma_seq_theta`` alone held its
    # steps to 0.43 deg against the 0.7-1.4 deg they are off the reference there. On
    # the shared logs' dumps the report's set gains most (fhw 0.448 -> 0.581, orebro
    # 0.394 -> 0.642 in precision), gmapping's defaults are level; logged odometry
    # that jitters per pose, which the loops cannot see, loses (fhw 0.690 -> 0.569;
    # docs/slam.md, session 20)
    filter_from_loops: bool = True
    # after the solve, the trajectory's scale measured by how crisp the end points of
    # the beams to crisp_range fall (``crispness.crisp_scale``), where the filter matched
    # with a shorter maxUrange: loop edges hardly see the scale, and a matcher that sees
    # only 6 m (the report's set) left the shared logs' trajectories 0.4-0.7 % off in
    # scale. On the shared logs the report's set gains (precision up on 11 of 15 runs,
    # csail 0.692 -> 0.757 and fhw 0.581 -> 0.702 at bag seed 0; orebro bag 1 loses
    # 0.028); gmapping's 80 m is left as it is (its scale within 0.2 %, and the
    # crispness there moved it by noise; docs/slam.md, session 21)
    scale_from_crispness: bool = True
    # where the filter's pose at a scan is the motion model's draw, not its match (the
    # match scored at most minimumScore), the filter's increment to it is the
    # odometry's with sampling noise added: left out, the odometry's edge stands alone
    # there. With the report's minimumScore of 100, fhw's 180 beams to 6 m score 61-138
    # (10th-90th percentile) and 43 % of its updates keep no particle's match
    # (docs/slam.md, session 23). Report's set, bag seeds 0-2, loop-closed: orebro's
    # ATE 0.213 / 0.084 / 0.560 -> 0.145 / 0.100 / 0.152 m, fhw's 0.127 / 0.111 /
    # 0.159 -> 0.101 / 0.117 / 0.152 m; precision up on 5 of the 9 runs it touches,
    # down on 4 by at most 0.044 (docs/slam.md, session 24)
    drop_unmatched: bool = True
    # with odometry_from_loops (loop_noise 'walk' or 'scale'), the odometry's translation stds
    # scaled by the factor the loops find for its heading stds: ``odometry_noise``
    # measures both against the filter, whose xy walk it gives to the odometry as it
    # does the heading's (aces bag 0: 0.030 m per m and 0.026 m per rad against the
    # converter's 0.02 and 0), and across a loop the translation's own share cannot
    # be told apart from the heading's lever arms (``odometry_scale_from_loops``), so
    # the heading's factor stands for both. docs/slam.md, session 25
    translation_from_loops: bool = True
    # a loop candidate scoring from weak_view_score up to min_view_score in view is
    # admitted only where it agrees with the last round's solution under that
    # solution's marginal covariance of the pair (``loop_mahalanobis`` <= weak_chi2,
    # chi^2 with 3 dof at 0.99); None: never. In that band 58-80 % of the matches on
    # the shared logs are false (freiburg-079's, ~2 m off where the graph is sure of
    # the pair), orebro's true ones score there too (its start passed again at the
    # end, 0.6 m off where no loop held it). docs/slam.md, session 27
    weak_view_score: Optional[float] = 0.5
    weak_chi2: float = 11.34
    # each round's loop candidates searched over window_sigmas standard deviations of
    # where the graph puts the pair (``pair_covariance``: the filter's and odometry's
    # chain at first, the last solution's after), from search_xy / search_theta up to
    # max_search_xy / max_search_theta; 0: the fixed window. A twin place inside the
    # fixed window outscores nothing when the true one lies outside it: on aces with
    # twice the converter's drift, five edges 3.4 m off along a corridor held the
    # solution at 0.84 m (0.17 m with the window; docs/slam.md, session 28)
    window_sigmas: float = 3.0
    max_search_xy: float = 4.0      # m
    max_search_theta: float = 0.35  # rad (20 deg)
    crisp_range: float = 30.0       # m
    crisp_beyond: float = 1.0       # m the laser must see beyond maxUrange to be used

    def __post_init__(self):
        if self.layout not in ('fused', 'estimate'):
            raise ValueError("LoopClosureParams.layout must be 'fused' or 'estimate', not %r"
                             % (self.layout,))
        if not 0.0 < self.filter_xy_floor <= 1.0:
            raise ValueError('LoopClosureParams.filter_xy_floor must be in (0, 1], not %r'
                             % (self.filter_xy_floor,))
        if self.odometry_calibration not in ('filter', 'loops', 'solution'):
            raise ValueError("LoopClosureParams.odometry_calibration must be 'filter', 'loops' "
                             "or 'solution', not %r" % (self.odometry_calibration,))
        if self.loop_noise not in ('scale', 'ml', 'walk'):
            raise ValueError("LoopClosureParams.loop_noise must be 'scale', 'ml' or 'walk', not %r"
                             % (self.loop_noise,))


@dataclass
class PoseGraph:
    """Nodes (N, 3) and edges: i, j, measured pose of j in i's frame z, information."""
    poses: np.ndarray
    i: List[int] = field(default_factory=list)
    j: List[int] = field(default_factory=list)
    z: List[np.ndarray] = field(default_factory=list)
    info: List[np.ndarray] = field(default_factory=list)
    loop: List[bool] = field(default_factory=list)

    def add(self, i: int, j: int, z: Sequence[float], info: np.ndarray, loop: bool) -> None:
        """Adds the edge "pose j seen from pose i is z" with 3x3 information ``info``."""
        self.i.append(int(i))
        self.j.append(int(j))
        self.z.append(np.asarray(z, dtype=float))
        self.info.append(np.asarray(info, dtype=float))
        self.loop.append(bool(loop))

    def arrays(self, keep: Optional[np.ndarray] = None):
        """The edges as arrays (i, j, z (E, 3), info (E, 3, 3)), optionally a subset."""
        i, j = np.asarray(self.i, np.int64), np.asarray(self.j, np.int64)
        z = np.asarray(self.z, float).reshape(-1, 3)
        info = np.asarray(self.info, float).reshape(-1, 3, 3)
        if keep is not None:
            i, j, z, info = i[keep], j[keep], z[keep], info[keep]
        return i, j, z, info


def _errors(poses, i, j, z):
    """Edge errors t2v(Z^-1 (X_i^-1 X_j)) (E, 3) and their Jacobians A, B (E, 3, 3)."""
    xi, xj = poses[i], poses[j]
    ti, tz = column(xi, 2), column(z, 2)      # contiguous: common/reproducible.py says why
    ci, si = np.cos(ti), np.sin(ti)
    cz, sz = np.cos(tz), np.sin(tz)
    dx, dy = xj[:, 0] - xi[:, 0], xj[:, 1] - xi[:, 1]
    # R_i^T (t_j - t_i) and its derivative by theta_i
    lx, ly = ci * dx + si * dy, -si * dx + ci * dy
    dlx, dly = -si * dx + ci * dy, -ci * dx - si * dy
    ux, uy = lx - z[:, 0], ly - z[:, 1]
    e = np.stack([cz * ux + sz * uy, -sz * ux + cz * uy,
                  wrap_angle(xj[:, 2] - xi[:, 2] - z[:, 2])], axis=1)
    E = len(i)
    # M = Rz^T Ri^T
    m00, m01 = cz * ci - sz * si, cz * si + sz * ci
    m10, m11 = -sz * ci - cz * si, -sz * si + cz * ci
    A = np.zeros((E, 3, 3))
    B = np.zeros((E, 3, 3))
    A[:, 0, 0], A[:, 0, 1] = -m00, -m01
    A[:, 1, 0], A[:, 1, 1] = -m10, -m11
    A[:, 0, 2] = cz * dlx + sz * dly
    A[:, 1, 2] = -sz * dlx + cz * dly
    A[:, 2, 2] = -1.0
    B[:, 0, 0], B[:, 0, 1] = m00, m01
    B[:, 1, 0], B[:, 1, 1] = m10, m11
    B[:, 2, 2] = 1.0
    return e, A, B


def chi2(poses: np.ndarray, i, j, z, info) -> np.ndarray:
    """Per-edge e^T Omega e at ``poses``."""
    e, _, _ = _errors(np.asarray(poses, float), i, j, z)
    return np.einsum('ea,eab,eb->e', e, info, e)


def _normal_equations(x: np.ndarray, i, j, z, info):
    """The Gauss-Newton system at poses ``x``: H (3N x 3N, sparse, node 0 held by a
    stiff prior) and b, for the edges (i, j, z, info)."""
    from scipy.sparse import coo_matrix
    n = len(x)
    r3 = np.arange(3)
    e, A, B = _errors(x, i, j, z)
    OA, OB = info @ A, info @ B
    blocks = [(i, i, np.einsum('eba,ebc->eac', A, OA)),
              (i, j, np.einsum('eba,ebc->eac', A, OB)),
              (j, i, np.einsum('eba,ebc->eac', B, OA)),
              (j, j, np.einsum('eba,ebc->eac', B, OB))]
    rows, cols, vals = [], [], []
    for bi, bj, h in blocks:
        rows.append((3 * bi[:, None, None] + r3[None, :, None]).repeat(3, 2).ravel())
        cols.append((3 * bj[:, None, None] + r3[None, None, :]).repeat(3, 1).ravel())
        vals.append(h.ravel())
    rows.append(r3)                      # the fixed first node: a stiff prior
    cols.append(r3)
    vals.append(np.full(3, 1e12))
    H = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                   shape=(3 * n, 3 * n)).tocsc()
    Oe = np.einsum('eab,eb->ea', info, e)
    b = np.zeros(3 * n)
    np.add.at(b, (3 * i[:, None] + r3).ravel(), np.einsum('eba,eb->ea', A, Oe).ravel())
    np.add.at(b, (3 * j[:, None] + r3).ravel(), np.einsum('eba,eb->ea', B, Oe).ravel())
    return H, b


def optimize_pose_graph(poses: np.ndarray, i, j, z, info, iterations: int = 20,
                        tol: float = 1e-6) -> np.ndarray:
    """Least-squares poses (N, 3) of the graph by Gauss-Newton; node 0 stays fixed."""
    from scipy.sparse.linalg import spsolve
    x = np.array(poses, dtype=float)
    n = len(x)
    if n < 2 or len(i) == 0:
        return x
    i, j = np.asarray(i, np.int64), np.asarray(j, np.int64)
    for _ in range(iterations):
        H, b = _normal_equations(x, i, j, z, info)
        dx = spsolve(H, -b).reshape(n, 3)
        if not np.all(np.isfinite(dx)):
            break
        x += dx
        x[:, 2] = wrap_angle(x[:, 2])
        if np.max(np.abs(dx)) < tol:
            break
    return x


def pair_covariance(x: np.ndarray, edges, pairs, z=None) -> np.ndarray:
    """Covariance (K, 3, 3) of each pair's relative pose (pose ``pairs[k][1]`` seen
    from ``pairs[k][0]``) under the graph ``edges`` (i, j, z, info) at poses ``x``
    (Gauss-Newton's H^-1): how sure the graph is of where the two poses lie. In the
    first pose's frame, or with ``z`` (K, 3) in the frame of the edge error against
    each z."""
    from scipy.sparse.linalg import splu
    x = np.asarray(x, float)
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    if len(pairs) == 0:
        return np.zeros((0, 3, 3))
    i, j, ze, info = edges
    H, _ = _normal_equations(x, np.asarray(i, np.int64), np.asarray(j, np.int64), ze, info)
    lu = splu(H)
    z = np.zeros((len(pairs), 3)) if z is None else np.asarray(z, float).reshape(-1, 3)
    _, A, B = _errors(x, pairs[:, 0], pairs[:, 1], z)
    out = np.empty((len(pairs), 3, 3))
    for k, (m, q) in enumerate(pairs):
        idx = np.r_[3 * m:3 * m + 3, 3 * q:3 * q + 3]
        rhs = np.zeros((H.shape[0], 6))
        rhs[idx, np.arange(6)] = 1.0
        sigma = lu.solve(rhs)[idx]                  # the pair's 6x6 marginal covariance
        J = np.hstack([A[k], B[k]])
        out[k] = J @ sigma @ J.T
    return out


def loop_mahalanobis(x: np.ndarray, edges, pairs, z, sigma_xy: float,
                     sigma_theta: float) -> np.ndarray:
    """Squared Mahalanobis distance (K,) of each candidate loop edge ``z[k]`` (pose
    ``pairs[k][1]`` seen from ``pairs[k][0]``) from the solution ``x`` of the graph
    ``edges`` (i, j, z, info), under the solution's marginal covariance of the pair
    (``pair_covariance``) plus the loop edge's own (sigma_xy m, sigma_theta rad): how
    far the match is from where the graph already puts the pair, in units of how sure
    the graph is of that (a pose-graph front end's gate for a candidate)."""
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    if len(pairs) == 0:
        return np.zeros(0)
    z = np.asarray(z, float).reshape(-1, 3)
    e, _, _ = _errors(np.asarray(x, float), pairs[:, 0], pairs[:, 1], z)
    C = pair_covariance(x, edges, pairs, z) + np.diag([sigma_xy ** 2, sigma_xy ** 2,
                                                        sigma_theta ** 2])
    return np.einsum('ka,ka->k', e, np.linalg.solve(C, e[:, :, None])[:, :, 0])


def search_windows(cov: np.ndarray, lp: 'LoopClosureParams') -> np.ndarray:
    """Half-widths (K, 2: m, rad) of the loop search for pairs of relative-pose
    covariance ``cov`` (K, 3, 3): ``window_sigmas`` standard deviations (the xy
    ellipse's major axis), clipped to [search_*, max_search_*]."""
    s_xy = np.sqrt(np.maximum(np.linalg.eigvalsh(cov[:, :2, :2])[:, -1], 0.0))
    s_th = np.sqrt(np.maximum(cov[:, 2, 2], 0.0))
    return np.column_stack([
        np.clip(lp.window_sigmas * s_xy, lp.search_xy, max(lp.search_xy, lp.max_search_xy)),
        np.clip(lp.window_sigmas * s_th, lp.search_theta,
                max(lp.search_theta, lp.max_search_theta))])


def scan_points(ranges, geometry, range_min: float, range_max: float,
                max_range: float) -> np.ndarray:
    """End points (M, 2) in the base frame of the beams with a return below max_range."""
    r = np.asarray(ranges, dtype=float)
    with np.errstate(invalid='ignore'):
        ok = np.isfinite(r) & (r > range_min) & (r < range_max - 0.01) & (r <= max_range)
    return geometry.offset + geometry.dirs[ok] * r[ok, None]


def _voxel(points, size):
    """One point (the first) per ``size`` voxel: evens out the density of a query."""
    if len(points) == 0:
        return points
    keys = np.floor(points / size).astype(np.int64)
    _, first = np.unique(keys[:, 0] * 1000003 + keys[:, 1], return_index=True)
    return points[np.sort(first)]


def _neighbourhood(poses, points, k, window, frame):
    """End points of scans k-window..k+window in the frame of pose ``frame``."""
    lo, hi = max(0, k - window), min(len(poses), k + window + 1)
    inv = inverse(frame)
    out = []
    for t in range(lo, hi):
        p = compose(inv, poses[t])
        c, s = np.cos(p[2]), np.sin(p[2])
        q = points[t]
        out.append(np.stack([p[0] + c * q[:, 0] - s * q[:, 1],
                             p[1] + s * q[:, 0] + c * q[:, 1]], axis=1))
    return np.vstack(out) if out else np.zeros((0, 2))


_BLOCK = 4        # offsets of the coarse level per block side in the branch-and-bound search


class _Field:
    """exp(-d^2 / 2 sigma^2) of the distance d to the nearest target end point."""

    def __init__(self, target, resolution, sigma, margin, region=None):
        """``region`` (lo (2,), hi (2,)): only this box is needed (where the query can
        land); the grid is cut to it and 8 sigma more (the field of a target point
        farther out is below 1e-13 there), so that long-range scans do not cost a
        field of their whole extent."""
        from scipy.ndimage import distance_transform_edt
        self.res = resolution
        lo, hi = target.min(axis=0) - margin, target.max(axis=0) + margin
        if region is not None:
            # on the cells of the uncut grid, so that cutting changes no cell's value
            lo_cut = np.asarray(region[0], float) - 8 * sigma
            lo = lo + np.maximum(np.floor((lo_cut - lo) / resolution), 0) * resolution
            hi = np.maximum(np.minimum(hi, np.asarray(region[1], float) + 8 * sigma), lo)
        self.origin = lo
        size = np.ceil((hi - lo) / resolution).astype(int) + 1
        occ = np.ones((size[1], size[0]), bool)
        c = np.floor((target - self.origin) / resolution).astype(int)
        inside = np.all((c >= 0) & (c < size), axis=1)
        occ[c[inside, 1], c[inside, 0]] = False
        d = distance_transform_edt(occ) * resolution
        self.value = np.exp(-0.5 * (d / sigma) ** 2)
        # the coarse level: the best value within 2 cells, so that a step of 2 cells
        # cannot step over the peak
        from scipy.ndimage import maximum_filter
        self.coarse = maximum_filter(self.value, size=3)
        # the bound of the branch-and-bound level: a block of BLOCK x BLOCK offsets of
        # the coarse level (steps of 2 cells) reaches cells up to BLOCK + 1 away
        self.bound = maximum_filter(self.coarse, size=2 * _BLOCK + 1)

    def cells(self, x, y, border):
        """Flat cell indices of points, kept ``border`` cells inside the grid, so that
        any offset up to ``border`` stays on it (match_correlative's margin keeps the
        clipped points' values 0)."""
        h, w = self.value.shape
        cx = np.clip(np.floor((x - self.origin[0]) / self.res).astype(np.int64), border,
                     w - 1 - border)
        cy = np.clip(np.floor((y - self.origin[1]) / self.res).astype(np.int64), border,
                     h - 1 - border)
        return cy * w + cx


def _placed(q, guess, th):
    """x, y of the query points q (M, 2) at pose ``guess`` turned by ``th`` more."""
    c, s = np.cos(guess[2] + th), np.sin(guess[2] + th)
    return guess[0] + c * q[:, 0] - s * q[:, 1], guess[1] + s * q[:, 0] + c * q[:, 1]


def _query_cells(fld, q, guess, thetas, border):
    """Flat cells (T, M) of the query points q (M, 2) at guess (+) each rotation, kept
    ``border`` cells inside the grid (the same cells for every call with that border)."""
    base = np.empty((len(thetas), len(q)), np.int64)
    for a, th in enumerate(thetas):
        base[a] = fld.cells(*_placed(q, guess, th), border)
    return base


def _search(fld, grid, q, guess, thetas, offsets, border=None, base=None):
    """Mean field value (T, O) of query points q (M, 2) at guess (+) each rotation, shifted
    by each offset (O, 2) in cells of the target frame (``border`` >= any offset:
    see _query_cells; ``base``: its cells, when already computed)."""
    w = fld.value.shape[1]
    flat = grid.ravel()
    shift = offsets[:, 1] * w + offsets[:, 0]
    border = int(np.abs(offsets).max()) if border is None else border
    if base is None:
        base = _query_cells(fld, q, guess, thetas, border)
    return np.stack([flat[b[None, :] + shift[:, None]].mean(axis=1) for b in base])


def _branch_and_bound(fld, q, guess, thetas, g, border, batch: int = 64):
    """(rotation, offset) of the best mean coarse-field value over the offsets g x g
    (cells, steps of 2) and ``thetas``: the same optimum as trying every pair, found
    by first scoring blocks of _BLOCK x _BLOCK offsets on an upper bound of the field
    (its maximum over the block's reach) and opening blocks best bound first, ``batch``
    at a time, until no unopened block's bound beats the best offset found (Olson
    2009's multi-resolution search, two levels)."""
    nb = -(-len(g) // _BLOCK)
    starts = np.arange(nb) * _BLOCK
    cb = g[np.minimum(starts + _BLOCK // 2, len(g) - 1)]      # block centres, cells
    centres = np.stack(np.meshgrid(cb, cb), axis=-1).reshape(-1, 2)
    w = fld.value.shape[1]
    # the query's cells at each rotation, shared by the bound and the blocks
    base = _query_cells(fld, q, guess, thetas, border)
    bound = _search(fld, fld.bound, q, guess, thetas, centres, border, base)
    coarse_flat = fld.coarse.ravel()
    # each block's members: offsets (cells) padded to _BLOCK^2 with a repeat of the first
    members = np.empty((nb * nb, _BLOCK * _BLOCK, 2), np.int64)
    for by in range(nb):
        for bx in range(nb):
            mx, my = g[starts[bx]:starts[bx] + _BLOCK], g[starts[by]:starts[by] + _BLOCK]
            m = np.stack(np.meshgrid(mx, my), axis=-1).reshape(-1, 2)
            members[by * nb + bx] = np.concatenate([m, np.repeat(m[:1], _BLOCK ** 2 - len(m), 0)])
    shift_m = members[..., 1] * w + members[..., 0]
    order = np.argsort(bound, axis=None)[::-1]
    best, best_th, best_off = -np.inf, thetas[len(thetas) // 2], np.zeros(2, np.int64)
    for k in range(0, len(order), batch):
        chunk = order[k:k + batch]
        chunk = chunk[bound.flat[chunk] > best]
        if len(chunk) == 0:
            break
        a, c = np.unravel_index(chunk, bound.shape)
        # (chunk, members, points) -> the mean over the points
        v = coarse_flat[base[a][:, None, :] + shift_m[c][:, :, None]].mean(axis=2)
        i, o = np.unravel_index(np.argmax(v), v.shape)
        if v[i, o] > best:
            best, best_th, best_off = v[i, o], thetas[a[i]], members[c[i], o]
    return best_th, best_off


def _peak_offsets(v: np.ndarray, at) -> tuple:
    """Sub-step position of the peak of ``v`` at index ``at`` along each axis, in
    steps (-0.5..0.5): the vertex of the parabola through the peak and its two
    neighbours (0 at an edge of the array or where the values are not a peak)."""
    out = []
    for axis in range(v.ndim):
        k = at[axis]
        if k == 0 or k == v.shape[axis] - 1:
            out.append(0.0)
            continue
        lo, mid, hi = (v[tuple(k + d if a == axis else at[a] for a in range(v.ndim))]
                       for d in (-1, 0, 1))
        curv = lo - 2.0 * mid + hi
        out.append(float(np.clip(0.5 * (lo - hi) / curv, -0.5, 0.5)) if curv < 0 else 0.0)
    return tuple(out)


def match_correlative(query: np.ndarray, target: np.ndarray, guess: Sequence[float],
                      lp: LoopClosureParams, window: Optional[Sequence[float]] = None):
    """Pose of the query's frame in the target's frame that best lays ``query`` (M, 2)
    over ``target`` (K, 2), searched around ``guess`` over ``window`` (half-widths, m
    and rad; None: ``lp.search_xy``, ``lp.search_theta``): (pose, score, ambiguous,
    number of query points after thinning)."""
    guess = np.asarray(guess, dtype=float)
    res = lp.resolution
    search_xy, search_theta = (lp.search_xy, lp.search_theta) if window is None else window
    q = _voxel(query, lp.voxel)
    # coarse: 2 cells, 1 deg
    n = int(round(search_xy / (2 * res)))
    g = np.arange(-n, n + 1) * 2
    offsets = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    na = int(round(search_theta / np.radians(1.0)))
    thetas = np.arange(-na, na + 1) * np.radians(1.0)
    border = int(g.max()) + 2                # cells: the largest offset tried
    # a point clipped to the border lies beyond the target's box by margin - border
    # cells and any offset keeps it 8 sigma from every target point: its value is 0
    # as if unclipped
    margin = 2 * border * res + 8 * lp.sigma
    region = None
    if len(q):
        # where the query's points can land: every rotation tried (the fine ones lie
        # within 1 deg of them), shifted by up to the border, and half a metre more
        reach = []
        for th in np.concatenate([thetas, thetas[[0, -1]] + np.radians([-1.0, 1.0])]):
            px, py = _placed(q, guess, th)
            reach.append([px.min(), py.min(), px.max(), py.max()])
        reach = np.array(reach)
        pad = border * res + 0.5
        region = (reach[:, :2].min(axis=0) - pad, reach[:, 2:].max(axis=0) + pad)
    fld = _Field(target, res, lp.sigma, margin, region)
    best_th, best_off = _branch_and_bound(fld, q, guess, thetas, g, border)
    # fine: 1 cell, 0.2 deg around the coarse peak
    g = np.arange(-2, 3)
    off_f = best_off + np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    th_f = best_th + np.arange(-5, 6) * np.radians(0.2)
    sf = _search(fld, fld.value, q, guess, th_f, off_f, border)
    af, of = np.unravel_index(np.argmax(sf), sf.shape)
    th, off = th_f[af], off_f[of] * res
    score = float(sf[af, of])
    if lp.subcell:
        cube = sf.reshape(len(th_f), len(g), len(g))        # theta, y, x
        iy, ix = divmod(int(of), len(g))
        d_th, d_y, d_x = _peak_offsets(cube, (int(af), iy, ix))
        th = th + d_th * np.radians(0.2)
        off = off + np.array([d_x, d_y]) * res
    # ambiguity on the exact field at the best rotation: any offset farther than
    # 3 sigma from the peak that scores nearly as well
    exact = _search(fld, fld.value, q, guess, np.array([th]), offsets, border)[0]
    far = hypot_xy(offsets * res - off) > 3 * lp.sigma + res
    ambiguous = bool(np.any(exact[far] > lp.ambiguity * score))
    pose = np.array([guess[0] + off[0], guess[1] + off[1], wrap_angle(guess[2] + th)])
    return pose, score, ambiguous, len(q)


def in_view(pts: np.ndarray, poses: np.ndarray, points: Sequence[np.ndarray], lo: int, hi: int,
            frame: Sequence[float], slack: float) -> np.ndarray:
    """Mask of the points ``pts`` (M, 2, in the frame of pose ``frame``) that one of the
    scans lo..hi-1 (end points ``points`` in their base frames at ``poses``) could have
    seen: within two beam spacings of one of its returns' bearings and no farther than
    that return + ``slack``. A match is judged on these only: the rest lies where the
    target has no evidence either way."""
    seen = np.zeros(len(pts), bool)
    for t in range(max(0, lo), min(len(poses), hi)):
        if len(points[t]) < 2:
            continue
        p = compose(inverse(poses[t]), frame)
        c, s = np.cos(p[2]), np.sin(p[2])
        qx = p[0] + c * pts[:, 0] - s * pts[:, 1]
        qy = p[1] + s * pts[:, 0] + c * pts[:, 1]
        tb = np.arctan2(column(points[t], 1), column(points[t], 0))
        order = np.argsort(tb)
        tb, tr = tb[order], hypot_xy(points[t][order])
        gap = 2.0 * max(float(np.median(np.diff(tb))), 1e-3)
        b = np.arctan2(qy, qx)
        # the returns either side of each bearing, across the +-pi seam too
        hi_ = np.searchsorted(tb, b) % len(tb)
        lo_ = hi_ - 1                          # -1: the last return, across the seam
        d_hi = np.abs(wrap_angle(b - tb[hi_]))
        d_lo = np.abs(wrap_angle(b - tb[lo_]))
        j = np.where(d_lo < d_hi, lo_, hi_)
        seen |= (np.minimum(d_lo, d_hi) <= gap) & (np.hypot(qx, qy) <= tr[j] + slack)
    return seen


def score_in_view(query: np.ndarray, pose: Sequence[float], target: np.ndarray, seen_mask,
                  lp: LoopClosureParams):
    """(mean field value, count) over the thinned query points (``query`` in its own
    frame, laid at ``pose`` in the target's) that ``seen_mask`` (a function of points in
    the target's frame, e.g. ``in_view``) keeps."""
    from scipy.spatial import cKDTree
    q = _voxel(query, lp.voxel)
    if len(q) == 0 or len(target) == 0:
        return 0.0, 0
    px, py = _placed(q, pose, 0.0)
    placed = np.stack([px, py], axis=1)
    keep = seen_mask(placed)
    if not keep.any():
        return 0.0, 0
    d, _ = cKDTree(target).query(placed[keep])
    return float(np.mean(np.exp(-0.5 * (d / lp.sigma) ** 2))), int(keep.sum())


def solve_robust(graph: PoseGraph, x0: np.ndarray, chi2_max: float, iterations: int = 20,
                 removed: Optional[set] = None):
    """((poses, kept edges mask), number removed): the graph solved from ``x0`` after
    removing, worst half first, the loop edges whose chi^2 stays above ``chi2_max``
    (an edge in ``removed`` stays out; the set is updated)."""
    removed = set() if removed is None else removed
    loop = np.asarray(graph.loop, bool)
    keep = np.ones(len(loop), bool)
    keep[list(removed)] = False
    dropped = 0
    while True:
        x = optimize_pose_graph(x0, *graph.arrays(keep), iterations=iterations)
        c2 = chi2(x, *graph.arrays())
        bad = loop & keep & (c2 > chi2_max)
        if not bad.any():
            return (x, keep), dropped
        worst = np.flatnonzero(bad)
        worst = worst[np.argsort(-c2[worst])][:max(1, len(worst) // 2)]
        keep[worst] = False
        removed.update(int(w) for w in worst)
        dropped += len(worst)


def calibrate_odometry(poses: np.ndarray, odometry: np.ndarray, trim: float = 4.0,
                       min_turn: float = np.pi):
    """Odometry poses (N, 3) with their systematic errors taken out, and the
    calibration (translation scale, turn gain, heading drift rad per m): fitted by
    least squares of the odometry's increments to the filter's ``poses`` (increments
    beyond ``trim`` x the median residual dropped: a filter that jumped). A
    mis-set wheel radius or wheel base biases every increment the same way; a
    graph's edges must carry zero-mean errors, so the bias goes before the noise is
    measured (``odometry_noise``). The turn gain is fitted only where the increments
    kept turn by ``min_turn`` rad in all (default half a turn); with fewer turns it
    stays 1, since a gain fitted to a few degrees of turning is noise (a square's four
    corners, all trimmed as outliers beside its straight runs, gave a gain of -0.62)."""
    x, od = np.asarray(poses, float), np.asarray(odometry, float)
    uo, uf = relative(od[:-1], od[1:]), relative(x[:-1], x[1:])
    dist = hypot_xy(uo)
    use = np.ones(len(uo), bool)
    for _ in range(3):
        scale = float((uf[use, :2] * uo[use, :2]).sum() / max((uo[use, :2] ** 2).sum(), 1e-12))
        A = np.stack([uo[:, 2], dist], 1)
        if np.abs(uo[use, 2]).sum() >= min_turn:
            (gain, drift), *_ = np.linalg.lstsq(A[use], uf[use, 2], rcond=None)
        else:                                    # too little turning to see a gain
            gain = 1.0
            drift = float((dist[use] * (uf[use, 2] - uo[use, 2])).sum()
                          / max((dist[use] ** 2).sum(), 1e-12))
        r_xy = hypot_xy(uf[:, :2] - scale * uo[:, :2])
        r_th = np.abs(wrap_angle(uf[:, 2] - A @ [gain, drift]))
        use = ((r_xy <= trim * max(np.median(r_xy[use]), 1e-9))
               & (r_th <= trim * max(np.median(r_th[use]), 1e-9)))
    uc = np.column_stack([scale * uo[:, :2], gain * uo[:, 2] + drift * dist])
    return _integrate(od[0], uc), (scale, float(gain), float(drift))


def odometry_noise(poses: np.ndarray, odometry: np.ndarray,
                   windows: Sequence[int] = (1, 2, 4, 8, 16), trim: float = 4.0,
                   with_filter: bool = False):
    """The odometry's error stds (a: m per m, b: m per rad, c: rad per m, d: rad per
    rad of motion, gmapping's motion model), measured against the filter's trajectory
    ``poses``, so that the odometry edges weigh what the bag's odometry is worth
    rather than what a yaml says (gmapping's srr..stt are inflated on purpose, for
    the particles' diversity).

    Over every window of k scans, the squared difference of the two relative motions
    is fitted (weighted non-negative least squares, both axes at once) by its
    expectation under that model: per scan, a translation error of variance
    a^2 dist^2 + b^2 rot^2 and a rotation error of variance c^2 dist^2 + d^2 rot^2,
    the rotation's propagated to the window's end (its lever arm), plus the filter's
    own error at the window's ends. Windows whose residual is beyond ``trim`` times
    the expected spread are dropped (a filter that jumped) and the fit repeated.
    ``with_filter``: also return the filter's own error, the std of one increment's
    error from its jitter (xy per axis in m, theta in rad), as a second tuple."""
    from scipy.optimize import nnls
    x, od = np.asarray(poses, float), np.asarray(odometry, float)
    n = len(x)
    if n < 4 or len(od) != n:
        raise ValueError('odometry_noise: %d poses, %d odometry poses' % (n, len(od)))
    inc = relative(od[:-1], od[1:])
    dd, rr = inc[:, 0] ** 2 + inc[:, 1] ** 2, inc[:, 2] ** 2     # per scan
    rows, ys, kinds = [], [], []
    for k in windows:
        if k >= n:
            continue
        t = np.arange(n - k)
        e = relative(od[t], od[t + k]) - relative(x[t], x[t + k])
        e[:, 2] = wrap_angle(e[:, 2])
        f = np.zeros((len(t), 6))                # a^2, b^2, c^2, d^2, filter xy, filter theta
        g = np.zeros((len(t), 6))
        for j in range(k):                       # the scan t+j -> t+j+1 of each window
            lever2 = ((od[t + k, :2] - od[t + j + 1, :2]) ** 2).sum(1)
            f[:, 0] += dd[t + j]
            f[:, 1] += rr[t + j]
            f[:, 2] += 0.5 * dd[t + j] * lever2
            f[:, 3] += 0.5 * rr[t + j] * lever2
            g[:, 2] += dd[t + j]
            g[:, 3] += rr[t + j]
        f[:, 4] = 1.0
        f[:, 5] = 0.5 * ((od[t + k, :2] - od[t, :2]) ** 2).sum(1)
        g[:, 5] = 2.0
        rows += [f, g]
        ys += [0.5 * (e[:, 0] ** 2 + e[:, 1] ** 2), e[:, 2] ** 2]
        kinds += [np.zeros(len(t), bool), np.ones(len(t), bool)]
    A, y, is_th = np.concatenate(rows), np.concatenate(ys), np.concatenate(kinds)
    # start: each axis weighted by its typical size, then by the expected variance
    expect = np.where(is_th, np.median(y[is_th]), np.median(y[~is_th])) + 1e-12
    use = np.ones(len(y), bool)
    for _ in range(4):
        w = 1.0 / expect
        coef, _ = nnls(A[use] * w[use, None], y[use] * w[use])
        expect = np.maximum(A @ coef, 1e-12)
        use = y <= trim ** 2 * expect            # y ~ expect x chi^2: beyond trim sigmas
    a, b, c, d = np.sqrt(coef[:4])
    if with_filter:
        # the filter's error at the two ends of a window: the std of its increment's
        # error from its own jitter (xy per axis, theta)
        return (float(a), float(b), float(c), float(d)), (float(np.sqrt(coef[4])),
                                                          float(np.sqrt(2.0 * coef[5])))
    return float(a), float(b), float(c), float(d)


def _loop_heading_errors(od: np.ndarray, i, j, z):
    """(e, lo, hi, sign) of loop edges i -> j measured ``z`` (K, 3): the odometry's
    ``od`` relative heading minus the edge's (rad), each edge's first and last pose
    index, and +1 where it runs forward along the path (j >= i), -1 where back."""
    i, j = np.asarray(i, np.int64), np.asarray(j, np.int64)
    e = wrap_angle(relative(od[i], od[j])[:, 2] - np.asarray(z, float).reshape(-1, 3)[:, 2])
    return e, np.minimum(i, j), np.maximum(i, j), np.where(j >= i, 1.0, -1.0)


def odometry_scale_from_loops(odometry: np.ndarray, i, j, z, sth: np.ndarray,
                              sigma_loop_theta: float) -> float:
    """The factor the odometry's per-step heading stds ``sth`` (rad) need for its
    relative headings across the loop edges (pose j seen from pose i, measured ``z``,
    std ``sigma_loop_theta`` rad) to agree with them: their median chi^2 matched to
    chi^2(1)'s (robust to a few wrong loops). The loop edges are a witness independent
    of the filter: ``odometry_noise`` can only measure the odometry against the
    filter, and where the filter walks, the odometry looks worse than it is (with the
    reference's own poses as odometry it measured 0.001-0.019 rad per m). Across a
    loop the translation's error is mostly the heading's through the lever arms and
    its own share cannot be told apart: the factor is applied to the translation's
    stds too (``LoopClosureParams.translation_from_loops``)."""
    e, lo, hi, _ = _loop_heading_errors(np.asarray(odometry, float), i, j, z)
    c_th = np.concatenate([[0.0], np.cumsum(np.asarray(sth, float) ** 2)])
    sum_th = c_th[hi] - c_th[lo]
    lo_s, hi_s = -3.0, 3.0                          # bisection on log10 of the factor
    for _ in range(60):
        mid = 0.5 * (lo_s + hi_s)
        if np.median(e ** 2 / (10.0 ** (2 * mid) * sum_th + sigma_loop_theta ** 2)) > 0.4549:
            lo_s = mid                              # 0.4549: the median of chi^2(1)
        else:
            hi_s = mid
    return float(10.0 ** (0.5 * (lo_s + hi_s)))


def odometry_scale_by_likelihood(odometry: np.ndarray, i, j, z, sth: np.ndarray,
                                 sigma_loop_theta: float, trim: float = 3.0, removed=(),
                                 log_range=(-2.0, 1.0), log_step: float = 0.02) -> float:
    """The factor for the odometry's per-step heading stds ``sth`` (rad) under which
    its relative headings across the loop edges (pose j seen from pose i, measured
    ``z``, std ``sigma_loop_theta`` rad) are likeliest, the edges' errors with the
    walk they share (``_shared_walk``): the edges of one revisit are one witness, so
    a revisit matched 30 times weighs little more than one matched once.
    ``odometry_scale_from_loops`` counts each edge alone, and a revisit with many edges
    sets its median. Edges beyond ``trim`` sigmas under that median scale are left out first, as are those
    indexed in ``removed``; with none left, 1."""
    od = np.asarray(odometry, float)
    i, j = np.asarray(i, np.int64), np.asarray(j, np.int64)
    z = np.asarray(z, float).reshape(-1, 3)
    e, lo, hi, sign = _loop_heading_errors(od, i, j, z)
    ok = np.ones(len(e), bool)
    ok[list(removed)] = False
    if not ok.any():
        return 1.0
    c = np.concatenate([[0.0], np.cumsum(np.asarray(sth, float) ** 2)])
    s1 = odometry_scale_from_loops(od, i[ok], j[ok], z[ok], sth, sigma_loop_theta)
    ok &= e ** 2 <= trim ** 2 * (s1 ** 2 * (c[hi] - c[lo]) + sigma_loop_theta ** 2)
    if not ok.any():
        return 1.0
    log_s, _ = _likeliest_walk_scale(e[ok], _shared_walk(c, lo[ok], hi[ok], sign[ok]),
                                     sigma_loop_theta, log_range, log_step)
    return float(10.0 ** log_s)


def _likeliest_walk_scale(e: np.ndarray, walk: np.ndarray, sigma_loop_theta: float,
                          log_range, log_step: float) -> tuple:
    """(log10 factor, log-likelihood): the factor on a grid of log10 factors over
    ``log_range`` under which the loop edges' heading errors ``e`` (rad) are likeliest,
    their covariance the odometry's shared walk ``walk`` (``_shared_walk``) scaled by
    its square plus ``sigma_loop_theta`` (rad) each; the factor's fit and the
    comparison of two odometries by their loops both ask it."""
    eye = np.eye(len(e)) * sigma_loop_theta ** 2
    grid = np.arange(log_range[0], log_range[1] + 1e-9, log_step)
    ll = [_normal_loglik(e, 10.0 ** (2 * ls) * walk + eye) for ls in grid]
    best = int(np.argmax(ll))
    return float(grid[best]), float(ll[best])


def _shared_walk(c_var: np.ndarray, lo: np.ndarray, hi: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """Covariance (K, K) of K loop edges' odometry heading errors: the variance the
    odometry accumulates (cumulative per-step variances ``c_var``) along the stretch
    of path two edges lo..hi have in common, signed by each edge's direction."""
    shared = np.maximum(c_var[np.minimum(hi[:, None], hi[None, :])]
                        - c_var[np.maximum(lo[:, None], lo[None, :])], 0.0)
    return shared * np.outer(sign, sign)


def _normal_loglik(e: np.ndarray, cov: np.ndarray) -> float:
    """log N(e; 0, cov) without its constant: the loop edges' errors ``e`` under
    their covariance ``cov`` (the fits of the odometry's heading noise compare it)."""
    L = np.linalg.cholesky(cov)
    w = np.linalg.solve(L, e)
    return -0.5 * float(w @ w) - float(np.log(np.diag(L).copy()).sum())


def heading_noise_from_loops(odometry: np.ndarray, i, j, z, s_dist: np.ndarray,
                             s_rot: np.ndarray, sigma_loop_theta: float, base: float = 0.001,
                             trim: float = 3.0, removed=(),
                             log_range=(-2.0, 1.0), log_step: float = 0.05) -> tuple:
    """(alpha, beta): the factors of the per-metre part ``s_dist`` and the per-radian
    part ``s_rot`` of the odometry's per-step heading stds (rad; a step's std is
    alpha s_dist + beta s_rot + ``base``) under which its relative headings across
    the loop edges (pose j seen from pose i, measured ``z``, std
    ``sigma_loop_theta``) are likeliest. ``odometry_scale_from_loops`` scales both
    parts by one factor; the filter-based fit (``odometry_noise``) makes the
    per-metre term about ten times too large where the filter walks and the
    per-radian term about right, so one factor cannot fit both.

    Maximum likelihood on a grid of log10 factors over ``log_range`` (steps of 5 x
    ``log_step``, then ``log_step`` around the best), the edges' errors with their
    covariances (the walk they share, as in
    ``heading_calibration_from_loops``: the edges of one revisit are one witness).
    Edges beyond ``trim`` sigmas under the one-factor scale are left out first, as
    are the edges indexed in ``removed``; with none left, (1, 1)."""
    od = np.asarray(odometry, float)
    i, j = np.asarray(i, np.int64), np.asarray(j, np.int64)
    e, lo, hi, sign = _loop_heading_errors(od, i, j, z)
    s_dist, s_rot = np.asarray(s_dist, float), np.asarray(s_rot, float)
    ok = np.ones(len(e), bool)
    ok[list(removed)] = False
    if ok.any():
        s1 = odometry_scale_from_loops(od, i[ok], j[ok], np.asarray(z, float).reshape(-1, 3)[ok],
                                       s_dist + s_rot + base, sigma_loop_theta)
        c1 = np.concatenate([[0.0], np.cumsum((s1 * (s_dist + s_rot + base)) ** 2)])
        ok &= e ** 2 <= trim ** 2 * (c1[hi] - c1[lo] + sigma_loop_theta ** 2)
    if not ok.any():
        return 1.0, 1.0
    e, lo, hi, sign = e[ok], lo[ok], hi[ok], sign[ok]
    eye = np.eye(len(e)) * sigma_loop_theta ** 2

    def loglik(la, lb):
        v = (10.0 ** la * s_dist + 10.0 ** lb * s_rot + base) ** 2
        return _normal_loglik(e, _shared_walk(np.concatenate([[0.0], np.cumsum(v)]), lo, hi, sign)
                              + eye)

    # a coarse grid (steps of 5 x log_step), then the fine one around its best point
    lo_l, hi_l = log_range
    coarse = np.arange(lo_l, hi_l + 1e-9, 5 * log_step)
    _, la, lb = max((loglik(a, b), a, b) for a in coarse for b in coarse)
    fine = np.arange(-5, 6) * log_step
    _, la, lb = max((loglik(a, b), a, b) for a in np.clip(la + fine, lo_l, hi_l)
                    for b in np.clip(lb + fine, lo_l, hi_l))
    return float(10.0 ** la), float(10.0 ** lb)


def loop_heading_loglik(odometry: np.ndarray, i, j, z, sth: np.ndarray,
                        sigma_loop_theta: float, keep=None, log_range=(-2.0, 1.0),
                        log_step: float = 0.05) -> float:
    """The log-likelihood of loop edges i -> j measured ``z`` (K, 3) under the
    odometry's relative headings across them, its per-step heading stds ``sth``
    (rad) scaled by the factor that makes them likeliest (a grid of log10 factors over
    ``log_range``): the edges' errors with the walk they share (``_shared_walk``)
    plus ``sigma_loop_theta`` (rad) each. Two odometries of the same scans compare by
    it with the edges their witness (``keep``: a mask of the edges to use)."""
    e, lo, hi, sign = _loop_heading_errors(np.asarray(odometry, float), i, j, z)
    if keep is not None:
        keep = np.asarray(keep, bool)
        e, lo, hi, sign = e[keep], lo[keep], hi[keep], sign[keep]
    if len(e) == 0:
        return 0.0
    walk = _shared_walk(np.concatenate([[0.0], np.cumsum(np.asarray(sth, float) ** 2)]),
                        lo, hi, sign)
    return _likeliest_walk_scale(e, walk, sigma_loop_theta, log_range, log_step)[1]


def calibration_by_loops(raw: np.ndarray, calibrated: np.ndarray, i, j, z, sth: np.ndarray,
                         sigma_loop_theta: float, trim: float = 3.0, removed=()) -> tuple:
    """(keep, loglik_raw, loglik_calibrated): whether the loop edges i -> j (measured
    ``z``) find the headings of the ``calibrated`` odometry (N, 3) likelier than the
    ``raw`` one's (``loop_heading_loglik``, per-step heading stds ``sth``, rad).
    calibrate_odometry fits the calibration to the filter's trajectory: where the
    filter walked or got lost, the fit bends the odometry with it (aces' logged
    odometry, ATE 0.073 m, came out 1.29 m off after a calibration to a lost
    filter). The loop edges are a witness independent of both. Edges indexed in
    ``removed`` are left out, and those beyond ``trim`` sigmas under either odometry
    (its one-factor scale, ``odometry_scale_from_loops``, fitted again on what is
    left until nothing changes): a wrong edge must not count against the odometry it
    is wrong for; with none left, keep."""
    z = np.asarray(z, float).reshape(-1, 3)
    i, j = np.asarray(i, np.int64), np.asarray(j, np.int64)
    ok = np.ones(len(z), bool)
    ok[list(removed)] = False
    if not ok.any():
        return True, 0.0, 0.0
    c = np.concatenate([[0.0], np.cumsum(np.asarray(sth, float) ** 2)])
    both = ok.copy()
    for od in (raw, calibrated):
        e, lo, hi, _ = _loop_heading_errors(np.asarray(od, float), i, j, z)
        inlier = ok.copy()
        for _ in range(5):                      # the scale on the inliers, then the trim again
            s = odometry_scale_from_loops(od, i[inlier], j[inlier], z[inlier], sth,
                                          sigma_loop_theta)
            again = ok & (e ** 2 <= trim ** 2 * (s ** 2 * (c[hi] - c[lo]) + sigma_loop_theta ** 2))
            if not again.any() or np.array_equal(again, inlier):
                break
            inlier = again
        both &= inlier
    ok = both
    if not ok.any():
        return True, 0.0, 0.0
    ll_raw, ll_cal = (loop_heading_loglik(od, i, j, z, sth, sigma_loop_theta, keep=ok)
                      for od in (raw, calibrated))
    return bool(ll_cal >= ll_raw), ll_raw, ll_cal


def heading_calibration_from_loops(odometry: np.ndarray, i, j, z, sth: np.ndarray,
                                   sigma_loop_theta: float, prior=(0.01, 0.001),
                                   trim: float = 3.0, removed=()) -> tuple:
    """(turn gain correction, heading drift correction in rad per m) that make the
    odometry's relative headings across the loop edges (pose j seen from pose i,
    measured ``z``, std ``sigma_loop_theta`` rad) agree with them: each increment's
    heading becomes u_theta (1 + gain) + drift x its distance. ``calibrate_odometry``
    fits both to the filter, whose walk biases them (on the shared logs the drift
    came out up to 0.0008 rad/m off the reference's, i.e. 4-5 deg over 100 m of
    path); across a loop edge the odometry's heading error is linear in both, so the
    loop edges measure them without the filter.

    Generalised least squares: the edges' errors share the odometry's walk along
    the stretch of path two edges have in common (per-step heading stds ``sth``), so
    the edges of one revisit count as one witness; a zero-mean prior of stds
    ``prior`` (a gain, rad per m) holds a direction the loops leave unmeasured (on a
    circuit the two are nearly one). Edges beyond ``trim`` sigmas of a fit on the
    variances alone are left out first, as are the edges indexed in ``removed``."""
    od = np.asarray(odometry, float)
    e, lo, hi, sign = _loop_heading_errors(od, i, j, z)
    u = relative(od[:-1], od[1:])
    c_rot = np.concatenate([[0.0], np.cumsum(u[:, 2])])
    c_dist = np.concatenate([[0.0], np.cumsum(hypot_xy(u))])
    c_var = np.concatenate([[0.0], np.cumsum(np.asarray(sth, float) ** 2)])
    # d e / d gain, d e / d drift of each edge's heading error
    G = np.stack([sign * (c_rot[hi] - c_rot[lo]), sign * (c_dist[hi] - c_dist[lo])], 1)
    # the edges' errors share the odometry's walk along their common stretch of path:
    # their covariance, not only their variances (edges from one revisit are one witness)
    C = _shared_walk(c_var, lo, hi, sign) + np.eye(len(e)) * sigma_loop_theta ** 2
    w = 1.0 / np.diag(C)
    ok = np.ones(len(e), bool)
    ok[list(removed)] = False
    if not ok.any():
        return 0.0, 0.0
    P = np.diag(np.asarray(prior, float) ** -2)
    # the wrong edges found by a fit on the variances alone (a fit with the
    # covariances can bend to a wrong edge through its correlated neighbours), then
    # the fit with the covariances on the rest
    k, use = np.zeros(2), ok
    for _ in range(6):
        r2 = (e + G @ k) ** 2 * w
        keep = ok & (r2 <= trim ** 2 * max(np.median(r2[ok]) / 0.4549, 1.0))
        k = -np.linalg.solve((G[keep] * w[keep, None]).T @ G[keep] + P,
                             (G[keep] * w[keep, None]).T @ e[keep])
        if (keep == use).all():
            break
        use = keep
    if not use.any():
        return 0.0, 0.0
    Ci = np.linalg.inv(C[np.ix_(use, use)])
    k = -np.linalg.solve(G[use].T @ Ci @ G[use] + P, G[use].T @ Ci @ e[use])
    return float(k[0]), float(k[1])


def recalibrate_heading(odometry: np.ndarray, gain: float, drift: float) -> np.ndarray:
    """The odometry poses (N, 3) re-integrated from its increments with each heading
    increment scaled by (1 + ``gain``) and ``drift`` (rad per m of its distance) added."""
    od = np.asarray(odometry, float)
    u = relative(od[:-1], od[1:])
    u[:, 2] = u[:, 2] * (1.0 + gain) + drift * hypot_xy(u)
    return _integrate(od[0], u)


def _integrate(start: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Poses (N + 1, 3) from ``start`` composed with the increments ``u`` (N, 3), each
    in the frame of the pose before it."""
    th = start[2] + np.concatenate([[0.0], np.cumsum(u[:, 2])])
    c, s = np.cos(th[:-1]), np.sin(th[:-1])
    step = np.stack([c * u[:, 0] - s * u[:, 1], s * u[:, 0] + c * u[:, 1]], 1)
    xy = start[:2] + np.concatenate([np.zeros((1, 2)), np.cumsum(step, 0)])
    return np.column_stack([xy, wrap_angle(th)])


def fuse_poses(a: np.ndarray, b: np.ndarray, var_a: np.ndarray, var_b: np.ndarray) -> np.ndarray:
    """Poses (N, 3): the inverse-variance average of two estimates ``a`` and ``b`` of
    the same relative poses (m, rad), with variances (N, 2) (per axis of xy, theta)."""
    a, b = np.asarray(a, float).reshape(-1, 3), np.asarray(b, float).reshape(-1, 3)
    va, vb = np.asarray(var_a, float).reshape(-1, 2), np.asarray(var_b, float).reshape(-1, 2)
    wa = vb / np.maximum(va + vb, 1e-300)           # a's share
    out = np.empty_like(a)
    out[:, :2] = b[:, :2] + wa[:, :1] * (a[:, :2] - b[:, :2])
    out[:, 2] = wrap_angle(b[:, 2] + wa[:, 1] * wrap_angle(a[:, 2] - b[:, 2]))
    return out


class _OdometryLayout:
    """The scans around a node laid out in its frame by the odometry's relative poses
    alone (``_FusedLayout``'s interface)."""

    def __init__(self, od):
        self.od = od

    def around(self, k: int, window: int) -> np.ndarray:
        """Poses (N, 3) with those of scans k-window..k+window in node k's frame."""
        n = len(self.od)
        lo, hi = max(0, k - window), min(n, k + window + 1)
        out = np.zeros((n, 3))
        out[lo:hi] = relative(np.broadcast_to(self.od[k], (hi - lo, 3)), self.od[lo:hi])
        return out


class _FusedLayout:
    """The scans around a node laid out in its frame by both sources: the filter's
    pose relative to the node (its error: its jitter at the two ends, bounded) and
    the odometry's (its error grows with every step between), averaged by their
    variances. Near the node the odometry counts most, farther out the filter; across
    a filter step the graph left out (a jump) the odometry alone."""

    def __init__(self, x0, od, use, sxy, sth, filter_sigma):
        self.x0, self.od, self.use = x0, od, use
        self.vxy, self.vth = np.asarray(sxy) ** 2, np.asarray(sth) ** 2
        self.fvar = np.array([filter_sigma[0] ** 2, filter_sigma[1] ** 2])
        self.cache = {}

    def around(self, k: int, window: int) -> np.ndarray:
        """Poses (N, 3) with those of scans k-window..k+window in node k's frame."""
        key = (k, window)
        if key not in self.cache:
            n = len(self.x0)
            lo, hi = max(0, k - window), min(n, k + window + 1)
            t = np.arange(lo, hi)
            rel_f = relative(np.broadcast_to(self.x0[k], (len(t), 3)), self.x0[t])
            rel_o = relative(np.broadcast_to(self.od[k], (len(t), 3)), self.od[t])
            var_o = np.zeros((len(t), 2))
            var_f = np.tile(self.fvar, (len(t), 1))
            for r, tt in enumerate(t):
                steps = np.arange(min(k, tt), max(k, tt))
                if len(steps) == 0:
                    var_f[r] = 0.0
                    continue
                # each step's heading error swings the rest of the way (its lever arm)
                lever2 = ((self.od[tt, :2] - self.od[steps + 1, :2]) ** 2).sum(1)
                if tt < k:
                    lever2 = ((self.od[tt, :2] - self.od[steps, :2]) ** 2).sum(1)
                var_o[r] = [(self.vxy[steps] + 0.5 * self.vth[steps] * lever2).sum(),
                            self.vth[steps].sum()]
                if not self.use[steps].all():
                    var_f[r] = 1e300             # the filter's pose there: not used
            fused = fuse_poses(rel_f, rel_o, var_f, var_o)
            out = np.zeros((n, 3))
            out[t] = fused
            self.cache[key] = out
        return self.cache[key]


_MIN_STD_XY = 0.002     # m: the least translation std of an odometry edge


def _odometry_stds(od: np.ndarray, sigma, floor) -> tuple:
    """(u, dist, rot, sxy, sth, floor_th) of the odometry poses ``od``: its increments,
    their lengths (m) and turns (rad), the translation and heading stds (m, rad) its
    errors ``sigma`` (a, b, c, d, as ``odometry_noise``) give each, and the least
    heading std the ``floor`` (``LoopClosureParams.odometry_floor``) allows."""
    a, b, c, d = sigma
    u = relative(od[:-1], od[1:])
    dist, rot = hypot_xy(u), np.abs(u[:, 2])
    return (u, dist, rot, a * dist + b * rot + _MIN_STD_XY, c * dist + d * rot + 0.001,
            floor[2] * dist + floor[3] * rot + 0.001)


def filter_heading_stds(total: np.ndarray, odometry: np.ndarray, floor: float) -> np.ndarray:
    """The filter's heading std (rad) per increment: the part of the heading walk
    ``total`` fitted between the two trajectories (``odometry_noise``, which cannot
    tell whose it is) that the loop edges do not give the odometry (its stds
    ``odometry``, re-weighed by them), at least ``floor`` (``sigma_seq_theta``). A
    three-cornered hat: the odometry-filter difference holds both errors, the loops
    measure the odometry's alone, so the rest is the filter's."""
    share = np.asarray(total, float) ** 2 - np.asarray(odometry, float) ** 2
    return np.maximum(floor, np.sqrt(np.maximum(share, 0.0)))


def _gate_sequential(seq: np.ndarray, u: np.ndarray, sxy: np.ndarray, sth: np.ndarray,
                     lp: LoopClosureParams) -> np.ndarray:
    """Mask of the filter's increments ``seq`` to keep: those within ``chi2_max`` of the
    odometry's ``u`` (stds ``sxy``, ``sth`` and the filter's ``sigma_seq_*`` together);
    all of them with ``gate_sequential`` off."""
    if not lp.gate_sequential:
        return np.ones(len(seq), bool)
    e = seq - u
    e[:, 2] = wrap_angle(e[:, 2])
    c2 = ((e[:, 0] ** 2 + e[:, 1] ** 2) / (sxy ** 2 + lp.sigma_seq_xy ** 2)
          + e[:, 2] ** 2 / (sth ** 2 + lp.sigma_seq_theta ** 2))
    return c2 <= lp.chi2_max


def scan_normal_information(points: np.ndarray, max_gap: float = 0.3,
                            min_normals: int = 5) -> np.ndarray:
    """The shape (2, 2, largest eigenvalue 1) of the information a scan's end points
    ``points`` (M, 2, beam order) give a match in x and y: the mean outer product of
    their surface normals, each from its two beam neighbours (none where those lie
    over ``max_gap`` m apart). In a corridor every normal points across it and the shape has no
    information along it: a scan match there keeps the motion model's guess (the
    degeneracy of Censi 2007's ICP covariance). With fewer than ``min_normals``
    normals, the identity."""
    p = np.asarray(points, float).reshape(-1, 2)
    if len(p) < 3:
        return np.eye(2)
    d = p[2:] - p[:-2]
    length = hypot_xy(d)
    ok = (length > 1e-6) & (length < max_gap)
    if ok.sum() < min_normals:
        return np.eye(2)
    n = np.stack([-d[ok, 1], d[ok, 0]], 1) / length[ok, None]
    J = n.T @ n / ok.sum()
    return J / np.linalg.eigvalsh(J)[-1]


def _filter_xy_shapes(seq: np.ndarray, points: Sequence[np.ndarray], floor: float) -> np.ndarray:
    """(N-1, 2, 2): for each filter increment ``seq`` t -> t+1, the xy information's
    shape of scan t+1 (``scan_normal_information``) in pose t's frame, each
    eigenvalue at least ``floor`` (1: the identity)."""
    shapes = np.tile(np.eye(2), (len(seq), 1, 1))
    if floor >= 1.0:
        return shapes
    for t, th in enumerate(seq[:, 2]):
        c, s = np.cos(th), np.sin(th)
        rot = np.array([[c, -s], [s, c]])
        w, v = np.linalg.eigh(rot @ scan_normal_information(points[t + 1]) @ rot.T)
        shapes[t] = (v * np.maximum(w, floor)) @ v.T
    return shapes


def close_loops(poses: np.ndarray, points: Sequence[np.ndarray],
                lp: Optional[LoopClosureParams] = None, log=None, odometry=None,
                odometry_sigma=None, matched=None):
    """Poses (N, 3) of the trajectory after loop closure, and what was done (a dict:
    loop edges tried, accepted, removed as inconsistent; with odometry, the filter's
    increments left out where it contradicts them, the odometry's measured stds and
    the filter's step jitter, ``filter_sigma``). ``odometry`` (N, 3): the
    odometry poses at the same scans, added as edges with stds ``odometry_sigma``
    (a, b, c, d: translation per m, translation per rad, rotation per m, rotation
    per rad; None: the odometry calibrated (``calibrate_odometry``) and its noise
    measured (``odometry_noise``) against ``poses``); with ``odometry_from_loops``
    the heading stds are then scaled by the loop edges (``odometry_loop_scale``),
    after the calibration is fitted again as ``odometry_calibration`` says
    (``odometry_loop_calibration``: the loops' correction of the turn gain and the
    drift; ``odometry_solution_calibration``: the fit to the last solution). With
    ``check_calibration``, the calibration is dropped where the first round's loop
    edges prefer the odometry's headings as logged (``odometry_calibration_by_loops``:
    kept or not, and the two log-likelihoods). With ``rematch``, the rounds after the
    first match the kept loop edges again on the last solution (``rematched``: how
    many matches replaced an edge's), with ``rematch_odometry`` on the odometry's
    layout of their scans too (``rematched_odometry``: how many of those).
    ``loop_edges``: the last round's kept loop edges (i, j, z: pose j seen from pose
    i). ``matched`` (N,) bools: whether the filter's pose at each scan is its scan
    match's (``GridSlamProcessor.matched_steps``); with odometry and
    ``drop_unmatched``, the filter's increment into an unmatched pose is left out
    (``unmatched``: how many). With ``window_sigmas``, each candidate is searched over
    the window the graph's covariance of the pair asks for (``widened``: how many were
    searched wider than ``search_xy`` / ``search_theta``)."""
    lp = lp or LoopClosureParams()
    x0 = np.array(poses, dtype=float).reshape(-1, 3)
    n = len(x0)
    stats = {'nodes': n, 'tried': 0, 'accepted': 0, 'ambiguous': 0, 'weak': 0,
             'removed': 0, 'loops': 0, 'rematched': 0, 'rematched_odometry': 0, 'widened': 0}
    if n < 3:
        return x0.copy(), stats
    graph = PoseGraph(x0)
    loop_info = np.diag([lp.sigma_loop_xy ** -2] * 2 + [lp.sigma_loop_theta ** -2])
    seq = relative(x0[:-1], x0[1:])                 # the filter's increments
    use = np.ones(n - 1, bool)
    measured = np.ones(n - 1, bool)                 # increments into a matched pose
    if matched is not None and lp.drop_unmatched and odometry is not None:
        m = np.asarray(matched, bool).reshape(-1)
        if len(m) != n:
            raise ValueError('close_loops: %d poses, %d matched flags' % (n, len(m)))
        measured = m[1:].copy()
    local = None                                    # the layout of the neighbourhoods
    rescale = False                                 # the odometry re-weighed by the loops
    check = False                                   # the calibration to be checked by loops
    if odometry is not None and n > lp.min_odometry_nodes:
        od = od_raw = np.asarray(odometry, float)
        if odometry_sigma is None:
            od, stats['odometry_calibration'] = calibrate_odometry(x0, od)
            check = lp.check_calibration
            odometry_sigma, filter_sigma = odometry_noise(x0, od, with_filter=True)
            odometry_sigma = np.maximum(odometry_sigma, lp.odometry_floor)
            stats['filter_sigma'] = filter_sigma
        stats['odometry_sigma'] = tuple(float(v) for v in odometry_sigma)
        c, d = odometry_sigma[2:]
        u, dist, rot, sxy, sth, floor_th = _odometry_stds(od, odometry_sigma, lp.odometry_floor)
        rescale = lp.odometry_from_loops
        if rescale:                             # the fitted stds, before the loops scale them
            sxy0, sth0 = sxy, sth
            gain = drift = 0.0                  # the loops' correction of the heading
        gated = _gate_sequential(seq, u, sxy, sth, lp)
        stats['sequential_gated'] = int((~gated).sum())
        use = gated & measured
        stats['unmatched'] = int((~measured).sum())
        for t in range(n - 1):
            graph.add(t, t + 1, u[t], np.diag([sxy[t] ** -2, sxy[t] ** -2, sth[t] ** -2]), False)
        if lp.layout == 'fused':
            fsig = np.maximum(stats.get('filter_sigma', (lp.sigma_seq_xy, lp.sigma_seq_theta)),
                              lp.filter_floor)
            local = _FusedLayout(x0, od, use, sxy, sth, fsig)
    first_seq = len(graph.i)
    xy_shape = _filter_xy_shapes(seq, points, lp.filter_xy_floor)

    def seq_info(t, sigma_theta=lp.sigma_seq_theta):
        """The information of the filter's increment t -> t+1 (zero where gated)."""
        info = np.zeros((3, 3))
        if use[t]:
            info[:2, :2] = xy_shape[t] * lp.sigma_seq_xy ** -2
            info[2, 2] = sigma_theta ** -2
        return info

    for t in range(n - 1):
        # re-weighed later, every filter increment has its edge; a gated one weighs 0
        graph.add(t, t + 1, seq[t], seq_info(t), False)
    step = hypot_xy(np.diff(x0[:, :2], axis=0))
    path = np.concatenate([[0.0], np.cumsum(step)])
    x = x0.copy()
    tried, removed = set(), set()
    scores = {}                                     # each loop edge's match score
    weak, solved = [], None                         # weak-band candidates; x's edges

    def x_edges():
        """Mask over the graph's edges of those the solution x solves (the edges added
        since the last solve are not in x)."""
        mask = np.zeros(len(graph.i), bool)
        mask[:len(solved)] = solved
        return mask

    def match_pair(m, k, layout, local=local, weak_ok=False, window=None):
        """The loop edge m -> k matched from the guess the poses ``layout`` (N, 3) give,
        over ``window`` (``match_correlative``), its scans laid out by them or by
        ``local`` (``_FusedLayout``, ``_OdometryLayout``):
        (pose or None, its score, why not: None, 'weak' or 'ambiguous'; with ``weak_ok``
        a match in the band from ``weak_view_score`` comes back as (pose, score, 'gate'))."""
        if local is None:
            lay_k, lay_m, frame_k, frame_m = layout, layout, layout[k], layout[m]
        else:
            lay_k, lay_m = local.around(k, lp.window), local.around(m, lp.target_window)
            frame_k = frame_m = np.zeros(3)
        query = _neighbourhood(lay_k, points, k, lp.window, frame_k)
        target = _neighbourhood(lay_m, points, m, lp.target_window, frame_m)
        if len(query) < lp.min_points or len(target) < lp.min_points:
            return None, 0.0, 'weak'
        pose, score, ambiguous, nq = match_correlative(query, target,
                                                       relative(layout[m], layout[k]), lp,
                                                       window)
        threshold = lp.min_score
        if lp.min_view_score > 0 and nq >= lp.min_points:
            threshold = lp.min_view_score
            score, nq = score_in_view(query, pose, target, lambda p: in_view(
                p, lay_m, points, m - lp.target_window, m + lp.target_window + 1, frame_m,
                lp.view_slack), lp)
        if ambiguous and nq >= lp.min_points and score >= threshold:
            return None, score, 'ambiguous'
        if (weak_ok and not ambiguous and nq >= lp.min_points and score < threshold
                and lp.weak_view_score is not None and score >= lp.weak_view_score):
            return pose, score, 'gate'
        if nq < lp.min_points or score < threshold:
            return None, score, 'weak'
        return pose, score, None

    for rnd in range(lp.rounds):
        if rnd > 0 and lp.rematch and local is None:
            # the loop edges matched again on the last solution's layout of their
            # neighbourhoods: the filter's, which the first round used, bends by its
            # heading jitter (docs/slam.md, session 17; the fused layout stays as built)
            layouts = [None]
            if lp.rematch_odometry and odometry is not None and n > lp.min_odometry_nodes:
                layouts.append(_OdometryLayout(od))     # as calibrated (or kept raw) by now
            for e in np.flatnonzero(np.asarray(graph.loop, bool)):
                if int(e) in removed:
                    continue
                for lay in layouts:
                    pose, score, _ = match_pair(graph.i[e], graph.j[e], x, lay)
                    # where the earlier layout was locally the better one (a precise
                    # filter, a solution pulled by the loops), its match lays the
                    # scans over each other better and stays
                    if pose is not None and score > scores[e]:
                        graph.z[e], scores[e] = pose, score
                        stats['rematched'] += 1
                        if lay is not None:
                            stats['rematched_odometry'] += 1
        pairs = []
        for k in range(0, n, lp.stride):
            far = np.flatnonzero(path[k] - path[:k + 1] >= lp.min_path)
            if len(far) == 0:
                continue
            gap = hypot_xy(x[far, :2] - x[k, :2])
            if gap.min() > lp.max_distance:
                continue
            m = int(far[np.argmin(gap)])
            if (m, k) not in tried:
                pairs.append((m, k))
        windows = [None] * len(pairs)
        if lp.window_sigmas > 0 and pairs:
            # how sure the graph is of each pair: its chain alone at first, then the
            # last solution's edges (this round's are not in x yet)
            mask = ~np.asarray(graph.loop, bool) if solved is None else x_edges()
            windows = search_windows(pair_covariance(x, graph.arrays(mask), pairs), lp)
            stats['widened'] += int(np.any(
                windows > [lp.search_xy, lp.search_theta], axis=1).sum())
        for (m, k), window in zip(pairs, windows):
            tried.add((m, k))
            stats['tried'] += 1
            pose, score, why = match_pair(m, k, x, weak_ok=lp.weak_view_score is not None,
                                          window=window)
            if why == 'gate':                   # decided below, against the last solution
                weak.append((m, k, pose, score))
                continue
            if pose is None:
                stats[why] += 1
                continue
            scores[len(graph.i)] = score
            graph.add(m, k, pose, loop_info, True)
            stats['accepted'] += 1
        if weak:
            if solved is None:                  # no solution to judge them by yet
                d2 = np.full(len(weak), np.inf)
            else:
                d2 = loop_mahalanobis(x, graph.arrays(x_edges()), [w[:2] for w in weak],
                                      [w[2] for w in weak], lp.sigma_loop_xy,
                                      lp.sigma_loop_theta)
            for (m, k, pose, score), q in zip(weak, d2):
                if q <= lp.weak_chi2:
                    scores[len(graph.i)] = score
                    graph.add(m, k, pose, loop_info, True)
                    stats['accepted'] += 1
                    stats['weak_accepted'] = stats.get('weak_accepted', 0) + 1
                else:
                    tried.discard((m, k))       # tried again on the next solution
                    stats['weak'] += 1
            weak = []
        loop = np.asarray(graph.loop, bool)
        if check and loop.sum() >= lp.min_scale_loops:
            check = False                       # once, by the first round's loop edges
            li, lj, lz, _ = graph.arrays(loop)
            u0 = relative(od_raw[:-1], od_raw[1:])
            u0[:, :2] *= stats['odometry_calibration'][0]
            od_scaled = _integrate(od_raw[0], u0)   # the filter's translation scale only
            kept, ll_raw, ll_cal = calibration_by_loops(od_scaled, od, li, lj, lz, sth,
                                                        lp.sigma_loop_theta)
            stats['odometry_calibration_by_loops'] = (kept, ll_raw, ll_cal)
            if not kept:                        # the odometry's headings as logged
                od = od_scaled
                u, dist, rot, sxy, sth, floor_th = _odometry_stds(od, odometry_sigma,
                                                                   lp.odometry_floor)
                sxy0, sth0 = sxy, sth
                gated = _gate_sequential(seq, u, sxy, sth, lp)
                stats['sequential_gated'] = int((~gated).sum())
                use = gated & measured
                for t in range(n - 1):          # the odometry's edges come first
                    graph.z[t] = u[t]
                    graph.info[t] = np.diag([sxy[t] ** -2, sxy[t] ** -2, sth[t] ** -2])
                    graph.info[first_seq + t] = seq_info(t)
                if local is not None:
                    local = _FusedLayout(x0, od, use, sxy, sth, fsig)
        if rescale and loop.sum() >= lp.min_scale_loops:
            li, lj, lz, _ = graph.arrays(loop)
            # the loop edges (indices among them) the last solve removed
            out = np.flatnonzero(np.isin(np.flatnonzero(loop), list(removed)))
            recal = lp.odometry_calibration
            if recal == 'loops' or (recal == 'solution' and rnd > 0):
                if recal == 'loops':
                    g, dr = heading_calibration_from_loops(od, li, lj, lz, sth, lp.sigma_loop_theta,
                                                           removed=out)
                    od = recalibrate_heading(od, g, dr)
                    gain, drift = (1.0 + gain) * (1.0 + g) - 1.0, drift * (1.0 + g) + dr
                    stats['odometry_loop_calibration'] = (gain, drift)
                else:                           # the last round's solution, loops and all
                    od, stats['odometry_solution_calibration'] = calibrate_odometry(x, od_raw)
                # (the translation's stds sxy stay as they were: a new scale moves them
                # by its own ~1 %)
                u, dist, rot, _, sth0, floor_th = _odometry_stds(od, odometry_sigma,
                                                                  lp.odometry_floor)
                for t in range(n - 1):              # the odometry's edges come first
                    graph.z[t] = u[t]
            if lp.loop_noise == 'ml':
                al, be = heading_noise_from_loops(od, li, lj, lz, c * dist, d * rot,
                                                  lp.sigma_loop_theta, removed=out)
                stats['odometry_loop_noise'] = (al, be)
                sth = np.maximum(al * c * dist + be * d * rot + 0.001, floor_th)
            else:
                if lp.loop_noise == 'walk':
                    s_th = odometry_scale_by_likelihood(od, li, lj, lz, sth0, lp.sigma_loop_theta,
                                                        removed=out)
                else:
                    s_th = odometry_scale_from_loops(od, li, lj, lz, sth0, lp.sigma_loop_theta)
                stats['odometry_loop_scale'] = s_th
                sth = np.maximum(s_th * sth0, floor_th)
                if lp.translation_from_loops:   # the fitted part, down to the floor
                    a_min, b_min = lp.odometry_floor[:2]
                    sxy = np.maximum(s_th * (sxy0 - _MIN_STD_XY),
                                     a_min * dist + b_min * rot) + _MIN_STD_XY
            for t in range(n - 1):              # the odometry's edges come first
                graph.info[t] = np.diag([sxy[t] ** -2, sxy[t] ** -2, sth[t] ** -2])
            fth = np.full(n - 1, lp.sigma_seq_theta)
            if lp.filter_from_loops:
                fth = filter_heading_stds(sth0, sth, lp.sigma_seq_theta)
                stats['filter_theta_rms'] = float(np.sqrt(np.mean(fth ** 2)))
            # the gate keeps sigma_seq_theta: the filter's share is inflated by the very
            # jumps the gate is there to catch (gated by the share, precision was lower
            # on 8 of 9 runs of aces, csail and fhw; docs/slam.md, session 20)
            gated = _gate_sequential(seq, u, sxy, sth, lp)
            stats['sequential_gated'] = int((~gated).sum())
            use = gated & measured
            for t in range(n - 1):
                graph.info[first_seq + t] = seq_info(t, fth[t])
        (x, keep), dropped = solve_robust(graph, x0, lp.chi2_max, lp.iterations, removed)
        solved = keep.copy()                    # the edges x is the solution of
        stats['removed'] += dropped
        loop = np.asarray(graph.loop, bool)
        if log:
            log('loop closure round %d: %d loop edges kept of %d'
                % (rnd + 1, int((loop & keep).sum()), int(loop.sum())))
        stats['loops'] = int((loop & keep).sum())
        li, lj, lz, _ = graph.arrays(loop & keep)
        stats['loop_edges'] = (li, lj, lz)
    if stats['loops'] == 0 and use.all():
        # nothing closed: the odometry edges alone would only re-weigh the filter's
        # own increments, which its scan matching already did
        return x0.copy(), stats
    return x, stats
