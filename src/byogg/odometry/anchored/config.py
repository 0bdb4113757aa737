"""Configuration of the ``anchored`` odometer: every threshold of tracking, pose, keyframes and D0.

The pixel-sized defaults are for 640x480: at 320x240 halving ``min_feature_distance_px``,
``border_px`` and ``surface_check_px`` keeps more corners on low-texture scenes.
"""

from __future__ import annotations

from dataclasses import dataclass

from byogg.validate import check_int, check_positive, check_range, fail

__all__ = ["AnchoredConfig"]

_P = "anchored."


@dataclass(frozen=True, slots=True)
class AnchoredConfig:
    """Parameters of the ``anchored`` odometer (defaults: 640x480 operating point).

    Attributes:
        max_features: most tracked points at any time.
        min_feature_distance_px: detected corners are local maxima of the corner response over a
            square of about this side, pixels (so roughly this far apart).
        feature_quality: a corner is kept when its response is at least this fraction of the
            strongest one in its grid cell.
        feature_block_px: corner detector block size, pixels (in the detection image).
        feature_min_eig: corners must have a minimum-eigenvalue response above this (OpenCV's
            ``cornerMinEigenVal`` units); it only rejects flat image regions.
        feature_noise_factor: corners must have a response above this times the median response of their
            grid cell (the noise floor of a plain surface under sensor noise; 0 = no test, the default: 3
            tracks more frames with camera effects and costs half the CPU, but loses accuracy on plain
            noise-free scenes; docs/results/odometry.md).
        min_isotropy: corners must have a ratio of the smaller to the larger eigenvalue of the
            gradient structure tensor over the KLT window of at least this (0 = no test): points on
            straight edges, whose KLT tracks slide along the edge, are not used.
        grid_cells: (columns, rows) of the detection grid; each cell gets its share of
            ``max_features`` (the share cells cannot use goes to the strongest corners elsewhere).
        detect_downsample: corners are detected on the image reduced by this integer factor
            (1 = full resolution; 2 is about 3 ms cheaper per keyframe at 640x480, slightly less
            accurate).
        border_px: corners and tracks closer than this to the image border are dropped, pixels.
        window_px: KLT window side, pixels (odd).
        pyramid_levels: KLT pyramid levels above the full image (0 = no pyramid).
        klt_iterations: KLT iterations per level.
        klt_epsilon_px: KLT convergence threshold, pixels.
        klt_min_eig: KLT's ``minEigThreshold``: windows whose spatial gradient matrix has a smaller
            minimum eigenvalue (per pixel, OpenCV's normalisation) are not tracked.
        fb_max_px: largest accepted forward-backward KLT error, pixels.
        ransac_reproj_px: the pixel part of the inlier tolerance (RANSAC and the final inliers).
        ransac_iterations: RANSAC iterations.
        ransac_confidence: RANSAC confidence in (0, 1).
        min_inliers: fewest inliers for a tracked pose.
        max_rmse_px: largest inlier reprojection RMSE for a tracked pose, pixels, each residual
            scaled by ``ransac_reproj_px`` / its point's tolerance (so at long range it is the
            plain RMSE in pixels).
        min_inlier_fraction: a pose must explain at least this fraction of the tracks that KLT
            followed (first pass or guided) and that it puts inside the image.
        point_sigma_m: metric uncertainty of an anchored point, metres; a point at depth ``z`` is an
            inlier within ``ransac_reproj_px + fx * point_sigma_m / z`` pixels.
        max_step_m: largest accepted camera displacement per frame since the last good one, metres.
        keyframe_min_tracks: add features when fewer inliers than this remain.
        keyframe_min_fraction: add features when the inliers fall below this fraction of the
            count right after the last keyframe.
        keyframe_min_interval: below ``keyframe_min_tracks`` (but above the fraction and twice
            ``min_inliers``), add features at most every this many frames.
        depth_edge_rel: a D0 pixel is on a depth edge when the second difference of the inverse
            depth across it (horizontally or vertically) exceeds this fraction of its inverse
            depth; also the largest such relative second difference in the smooth-surface test.
        depth_edge_window_px: pixels within a square of this side around a depth edge or a missing
            depth are not used, pixels (odd).
        min_depth_m: nearest usable depth, metres.
        max_depth_m: farthest usable depth, metres.
        search_depth_factor: new features are searched between the tracked depths divided and
            multiplied by this factor (> 1).
        raymarch_step_px: ray-cast sample spacing along the epipolar line in F0, pixels.
        raymarch_max_samples: most ray-cast samples per new feature.
        raymarch_max_gap_px: longest stretch of the ray, in F0 pixels along the epipolar line, over
            pixels without depth that may precede the crossing (over a depth-edge band the ray must
            instead stay in front of the band's nearest surface).
        surface_check_px: a new feature is kept only when the rays this many pixels left, right,
            above and below it meet the same smooth D0 surface (0 = no test).
        surface_depth_span: those rays are searched up to this relative depth behind the centre's.
        depth_sigma_m: with ``frame_depth``, the standard deviation of a measured depth is this...
        depth_sigma_per_m2: ...plus this times the depth squared (per square metre).
        icp_step_px: with ``frame_depth``, when the image gives no pose, ICP of the frame's depth (every
            this many pixels) on the last good frame's (:mod:`~byogg.odometry.anchored.icp`; 0 = never).
        icp_max_dist_m: its largest distance of a point pair, metres.
        icp_min_fraction: its pairs must cover at least this fraction of the frame's depth points.
        prior_min_inliers: with fewer points than ``min_inliers`` (a plain surface filling the view),
            a pose from at least this many together with the constant-velocity prior is accepted
            (0 = never).
        prior_sigma_fraction: the prior's standard deviation as a fraction of the predicted step...
        prior_sigma_min_m: ...at least this in translation, metres...
        prior_sigma_min_deg: ...and this in rotation, degrees.
        frame_depth: anchor new points on each frame's own depth when the frame has one (an RGB-D
            camera, a recording with ``depth/``) instead of ray casting them onto D0; off in the
            paper's monocular setting, where only D0 exists.
        max_candidates: most corners without depth tracked until they can be triangulated
            (:mod:`~byogg.odometry.anchored.candidates`; 0 = only points on D0).
        min_parallax_deg: a candidate is triangulated once its first and current rays are this far apart.
        candidate_max_px: a candidate must reproject within this in its first and current views, pixels.
        predict_motion: start KLT from a constant-velocity prediction of the points (first try).
        retry_with_motion: when the first try fails, track again from the constant-velocity
            prediction (from the last position when ``predict_motion``).
        motion_max_gap_s: the velocity is kept only between accepted poses at most this far apart in
            time, and extrapolated at most this far, seconds.
        relocalise: when tracking fails, find the pose by ORB matches against the keyframe map.
        map_keyframes: most keyframes in the map (F0 included).
        map_min_baseline: a map keyframe is added when the camera moved by more than this times
            the median depth of every map keyframe's points...
        map_min_rotation_deg: ...or rotated by more than this, degrees.
        reobserve_levels: at a keyframe, the nearest map keyframe's points that the pose puts in view
            are tracked again from its image, with this many pyramid levels (-1 = never).
        reloc_features: corners detected (per level) in a frame to relocalise.
        reloc_levels: image levels searched for them (1 = full resolution, 2 = also half, ...).
        reloc_ratio: Lowe's ratio of the best to the second-best Hamming distance.
        reloc_reproj_px: PnP-RANSAC inlier threshold of the relocalisation, pixels.
        reloc_iterations: its RANSAC iterations.
        reloc_min_inliers: fewest RANSAC inliers for a relocalised pose.
        reloc_min_inlier_ratio: ...and at least this fraction of the ratio-test matches.
        guided_retrack: track lost or disagreeing points again from where the first pose puts them.
        guided_pyramid_levels: pyramid levels of that second KLT pass.
    """

    max_features: int = 300
    min_feature_distance_px: float = 12.0
    feature_quality: float = 0.001
    feature_block_px: int = 7
    feature_min_eig: float = 1e-6
    feature_noise_factor: float = 0.0
    min_isotropy: float = 0.05
    grid_cells: tuple[int, int] = (4, 3)
    detect_downsample: int = 1
    border_px: int = 8
    window_px: int = 15
    pyramid_levels: int = 3
    klt_iterations: int = 20
    klt_epsilon_px: float = 0.01
    klt_min_eig: float = 1e-5
    fb_max_px: float = 0.5
    ransac_reproj_px: float = 1.5
    ransac_iterations: int = 100
    ransac_confidence: float = 0.999
    min_inliers: int = 20
    max_rmse_px: float = 1.2
    min_inlier_fraction: float = 0.35
    point_sigma_m: float = 2e-4
    max_step_m: float = 0.1
    keyframe_min_tracks: int = 150
    keyframe_min_fraction: float = 0.6
    keyframe_min_interval: int = 2
    depth_edge_rel: float = 0.04
    depth_edge_window_px: int = 5
    min_depth_m: float = 0.005
    max_depth_m: float = 5.0
    search_depth_factor: float = 2.0
    raymarch_step_px: float = 1.0
    raymarch_max_samples: int = 256
    raymarch_max_gap_px: float = 8.0
    surface_check_px: int = 7
    surface_depth_span: float = 0.25
    depth_sigma_m: float = 0.0005
    depth_sigma_per_m2: float = 0.0015
    icp_step_px: int = 4
    icp_max_dist_m: float = 0.03
    icp_min_fraction: float = 0.3
    prior_min_inliers: int = 8
    prior_sigma_fraction: float = 0.5
    prior_sigma_min_m: float = 0.001
    prior_sigma_min_deg: float = 0.5
    frame_depth: bool = False
    max_candidates: int = 150
    min_parallax_deg: float = 3.0
    candidate_max_px: float = 2.0
    predict_motion: bool = False
    retry_with_motion: bool = True
    motion_max_gap_s: float = 0.5
    relocalise: bool = True
    map_keyframes: int = 10
    map_min_baseline: float = 0.15
    map_min_rotation_deg: float = 15.0
    reobserve_levels: int = 2
    reloc_features: int = 600
    reloc_levels: int = 2
    reloc_ratio: float = 0.8
    reloc_reproj_px: float = 3.0
    reloc_iterations: int = 200
    reloc_min_inliers: int = 25
    reloc_min_inlier_ratio: float = 0.25
    guided_retrack: bool = True
    guided_pyramid_levels: int = 1

    def __post_init__(self) -> None:
        check_int(_P + "max_features", self.max_features, min_value=8)
        for name in (
            "feature_block_px", "klt_iterations", "ransac_iterations", "raymarch_max_samples", "reloc_iterations"
        ):
            check_int(_P + name, getattr(self, name), min_value=1)
        check_int(_P + "map_keyframes", self.map_keyframes, min_value=1)
        check_int(_P + "reloc_features", self.reloc_features, min_value=8)
        check_int(_P + "max_candidates", self.max_candidates, min_value=0)
        check_int(_P + "icp_step_px", self.icp_step_px, min_value=0)
        check_range(_P + "icp_min_fraction", self.icp_min_fraction, 0.0, 1.0)
        if self.prior_min_inliers != 0:
            check_int(_P + "prior_min_inliers", self.prior_min_inliers, min_value=6)
        check_int(_P + "reloc_levels", self.reloc_levels, min_value=1, max_value=4)
        check_int(_P + "keyframe_min_interval", self.keyframe_min_interval, min_value=1)
        check_int(_P + "reobserve_levels", self.reobserve_levels, min_value=-1, max_value=6)
        for name in ("min_inliers", "keyframe_min_tracks", "reloc_min_inliers"):  # PnP needs at least 6 points
            check_int(_P + name, getattr(self, name), min_value=6)
        if self.min_inliers > self.max_features:
            fail(_P + "min_inliers", f"<= max_features ({self.max_features})", self.min_inliers)
        for name in ("window_px", "depth_edge_window_px"):
            v = getattr(self, name)
            check_int(_P + name, v, min_value=3)
            if v % 2 != 1:
                fail(_P + name, "an odd integer >= 3", v)
        check_int(_P + "pyramid_levels", self.pyramid_levels, min_value=0, max_value=6)
        check_int(_P + "border_px", self.border_px, min_value=0)
        for name in (
            "min_feature_distance_px",
            "klt_epsilon_px",
            "fb_max_px",
            "ransac_reproj_px",
            "max_rmse_px",
            "max_step_m",
            "depth_edge_rel",
            "min_depth_m",
            "raymarch_step_px",
            "raymarch_max_gap_px",
            "klt_min_eig",
            "surface_depth_span",
            "motion_max_gap_s",
            "map_min_baseline",
            "reloc_reproj_px",
            "min_parallax_deg",
            "candidate_max_px",
            "prior_sigma_fraction",
            "prior_sigma_min_m",
            "prior_sigma_min_deg",
            "depth_sigma_m",
            "icp_max_dist_m",
        ):
            check_positive(_P + name, getattr(self, name))
        for name in ("feature_min_eig", "feature_noise_factor", "point_sigma_m", "map_min_rotation_deg", "depth_sigma_per_m2"):
            check_positive(_P + name, getattr(self, name), allow_zero=True)
        check_range(_P + "min_isotropy", self.min_isotropy, 0.0, 1.0, hi_open=True)
        check_range(_P + "feature_quality", self.feature_quality, 0.0, 1.0, lo_open=True, hi_open=True)
        check_range(_P + "ransac_confidence", self.ransac_confidence, 0.0, 1.0, lo_open=True, hi_open=True)
        check_range(_P + "keyframe_min_fraction", self.keyframe_min_fraction, 0.0, 1.0, hi_open=True)
        check_range(_P + "min_inlier_fraction", self.min_inlier_fraction, 0.0, 1.0, hi_open=True)
        check_range(_P + "reloc_ratio", self.reloc_ratio, 0.0, 1.0, lo_open=True)
        check_range(_P + "reloc_min_inlier_ratio", self.reloc_min_inlier_ratio, 0.0, 1.0)
        if not self.max_depth_m > self.min_depth_m:
            fail(_P + "max_depth_m", f"> min_depth_m ({self.min_depth_m})", self.max_depth_m)
        check_range(_P + "search_depth_factor", self.search_depth_factor, 1.0, lo_open=True)
        cells = self.grid_cells
        if not (
            isinstance(cells, tuple)
            and len(cells) == 2
            and all(isinstance(c, int) and not isinstance(c, bool) and c >= 1 for c in cells)
        ):
            fail(_P + "grid_cells", "a (columns, rows) tuple of integers >= 1", cells)
        check_int(_P + "detect_downsample", self.detect_downsample, min_value=1, max_value=4)
        check_int(_P + "surface_check_px", self.surface_check_px, min_value=0)
        check_int(_P + "guided_pyramid_levels", self.guided_pyramid_levels, min_value=0, max_value=6)
