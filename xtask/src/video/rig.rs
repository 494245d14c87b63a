//! The two rigged 2D meshes of the video experiment (paper §4.2, Fig. 9):
//! a human arm (upper arm, forearm, hand; linear-blend skinned with smooth
//! weights near the elbow and the wrist) and its proxy, two rectangular boxes
//! hinged at one end (rigid). Both follow the same joint-angle curve.
//!
//! Coordinates are those of a 128 × 128 canvas (x right, y down); the
//! renderer scales them to the image size.

use std::f64::consts::PI;

/// Number of frames of each sequence.
pub const FRAMES: usize = 200;
/// Last frame of the flexing part (frames `0..=FLEX_END` flex, the rest open).
pub const FLEX_END: usize = 119;
/// Elbow angle at the first frame (radians; positive flexes upwards).
pub const ELBOW_START: f64 = 0.0;
/// Elbow angle at the end of the flexing (radians).
pub const ELBOW_FLEXED: f64 = 120.0 * PI / 180.0;
/// Elbow angle at the last frame: the opening goes past the straight pose.
pub const ELBOW_END: f64 = -25.0 * PI / 180.0;
/// The wrist bends along with the elbow by this fraction of its angle.
pub const WRIST_RATIO: f64 = 0.35;

/// Side of the canvas the rig coordinates refer to.
pub const CANVAS: f64 = 128.0;
/// Shoulder (fixed) position.
pub const SHOULDER: [f64; 2] = [18.0, 80.0];
/// Upper-arm length (shoulder to elbow); the upper box has the same.
pub const UPPER: f64 = 46.0;
/// Forearm length (elbow to wrist).
pub const FORE: f64 = 38.0;
/// Hand length (wrist to fingertip).
pub const HAND: f64 = 17.0;
/// Half-width of the blending zone of the skinning weights around a joint.
pub const BLEND: f64 = 6.0;

/// Smoothstep `3u² − 2u³` on [0, 1] (clamped).
fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Share of the smoothstep in the easing of the joint curve (the rest is linear).
pub const EASE: f64 = 0.4;

/// The easing of the joint curve: `(1 − EASE) u + EASE smoothstep(u)`. Not
/// fully eased: a curve that stops at its ends makes consecutive frames
/// there (nearly) identical, duplicate atoms of an embedding.
fn ease(u: f64) -> f64 {
    (1.0 - EASE) * u.clamp(0.0, 1.0) + EASE * smoothstep(u)
}

/// Joint angles of one frame (radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Elbow (forearm relative to the upper arm; the hinge of the boxes).
    pub elbow: f64,
    /// Wrist (hand relative to the forearm; the boxes have none).
    pub wrist: f64,
}

/// The joint angles of `frame` (0-based, `< FRAMES`): partly eased flexing from
/// [`ELBOW_START`] to [`ELBOW_FLEXED`] over frames `0..=FLEX_END`, then eased
/// opening to [`ELBOW_END`] at the last frame. The same curve drives both rigs.
pub fn pose(frame: usize) -> Pose {
    let elbow = if frame <= FLEX_END {
        ELBOW_START + (ELBOW_FLEXED - ELBOW_START) * ease(frame as f64 / FLEX_END as f64)
    } else {
        let u = (frame - FLEX_END) as f64 / (FRAMES - 1 - FLEX_END) as f64;
        ELBOW_FLEXED + (ELBOW_END - ELBOW_FLEXED) * ease(u)
    };
    Pose { elbow, wrist: WRIST_RATIO * elbow }
}

/// A 2D triangle mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh2 {
    /// Vertex positions.
    pub positions: Vec<[f64; 2]>,
    /// Triangles (indices into `positions`).
    pub triangles: Vec<[usize; 3]>,
}

/// A 2D rigid motion: rotation by `angle` about `pivot`, then translation `shift`.
#[derive(Debug, Clone, Copy)]
struct Motion {
    pivot: [f64; 2],
    angle: f64,
    shift: [f64; 2],
}

impl Motion {
    fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        // y points down on the canvas: a positive angle turns the limb upwards.
        let (s, c) = (-self.angle).sin_cos();
        let (dx, dy) = (p[0] - self.pivot[0], p[1] - self.pivot[1]);
        [self.pivot[0] + c * dx - s * dy + self.shift[0], self.pivot[1] + s * dx + c * dy + self.shift[1]]
    }
}

/// Bone motions of a pose: upper (fixed), forearm (about the elbow), hand
/// (about the wrist, carried by the forearm).
fn bones(pose: Pose) -> [Motion; 3] {
    let elbow = [SHOULDER[0] + UPPER, SHOULDER[1]];
    let wrist = [elbow[0] + FORE, elbow[1]];
    let fore = Motion { pivot: elbow, angle: pose.elbow, shift: [0.0, 0.0] };
    let moved_wrist = fore.apply(wrist);
    let hand = Motion {
        pivot: wrist,
        angle: pose.elbow + pose.wrist,
        shift: [moved_wrist[0] - wrist[0], moved_wrist[1] - wrist[1]],
    };
    [Motion { pivot: SHOULDER, angle: 0.0, shift: [0.0, 0.0] }, fore, hand]
}

/// Half-width of the arm at distance `s` from the shoulder (rest pose):
/// upper arm 8 → 6.5, a slight elbow bulge, forearm 6.5 → 5, a wider palm,
/// a rounded fingertip.
fn arm_half_width(s: f64) -> f64 {
    let elbow = UPPER;
    let wrist = UPPER + FORE;
    let tip = wrist + HAND;
    let base = if s <= elbow {
        8.0 - 1.5 * s / elbow
    } else if s <= wrist {
        6.5 - 1.5 * (s - elbow) / FORE
    } else {
        let u = (s - wrist) / HAND;
        // Palm widens to 6 then the fingers round off to the tip.
        5.0 + 1.0 * (PI * u).sin() * (1.0 - u) * 2.0
    };
    let bulge = 0.8 * (-((s - elbow) / 4.0).powi(2)).exp();
    let end = (tip - s).max(0.0);
    let round = if end < 4.0 { (1.0 - (1.0 - end / 4.0).powi(2)).sqrt() } else { 1.0 };
    (base + bulge) * round
}

/// Skinning weights (upper, forearm, hand) at distance `s` along the arm:
/// smoothstep blends of width `2 BLEND` centred on the elbow and the wrist.
pub fn arm_weights(s: f64) -> [f64; 3] {
    let to_fore = smoothstep((s - (UPPER - BLEND)) / (2.0 * BLEND));
    let to_hand = smoothstep((s - (UPPER + FORE - BLEND)) / (2.0 * BLEND));
    [1.0 - to_fore, to_fore * (1.0 - to_hand), to_fore * to_hand]
}

/// Cross-sections of the arm mesh (distances from the shoulder).
fn sections() -> Vec<f64> {
    let length = UPPER + FORE + HAND;
    let n = 104;
    (0..=n).map(|i| length * i as f64 / n as f64).collect()
}

/// The arm in its rest pose (straight, horizontal) with the skinning weights
/// of every vertex: a strip of quads between two vertices per cross-section.
pub fn arm_rest() -> (Mesh2, Vec<[f64; 3]>) {
    let mut positions = Vec::new();
    let mut weights = Vec::new();
    for s in sections() {
        let w = arm_half_width(s);
        for side in [-1.0, 1.0] {
            positions.push([SHOULDER[0] + s, SHOULDER[1] + side * w]);
            weights.push(arm_weights(s));
        }
    }
    let n = positions.len() / 2;
    let mut triangles = Vec::new();
    for i in 0..n - 1 {
        let (a, b, c, d) = (2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3);
        triangles.push([a, c, b]);
        triangles.push([b, c, d]);
    }
    // The shoulder end is cut by the image's left side; close it with a flat edge.
    (Mesh2 { positions, triangles }, weights)
}

/// The arm posed: linear-blend skinning `p' = Σ_b w_b T_b p`.
pub fn arm(pose: Pose) -> Mesh2 {
    let (rest, weights) = arm_rest();
    let motions = bones(pose);
    let positions = rest
        .positions
        .iter()
        .zip(&weights)
        .map(|(&p, w)| {
            let mut q = [0.0, 0.0];
            for (m, &wb) in motions.iter().zip(w) {
                let r = m.apply(p);
                q[0] += wb * r[0];
                q[1] += wb * r[1];
            }
            q
        })
        .collect();
    Mesh2 { positions, triangles: rest.triangles }
}

/// Half-height of both boxes.
pub const BOX_HALF_HEIGHT: f64 = 6.5;
/// Length of the second box (hinged at the elbow).
pub const BOX_FORE: f64 = FORE + HAND;

/// The two boxes posed: the first fixed along the upper arm, the second
/// rotated rigidly about the hinge (the elbow) by the elbow angle.
pub fn boxes(pose: Pose) -> Mesh2 {
    let [upper, fore, _] = bones(pose);
    let (x0, y0) = (SHOULDER[0], SHOULDER[1]);
    let h = BOX_HALF_HEIGHT;
    let rect = |a: f64, b: f64| [[a, y0 - h], [b, y0 - h], [b, y0 + h], [a, y0 + h]];
    let mut positions = Vec::new();
    for p in rect(x0, x0 + UPPER) {
        positions.push(upper.apply(p));
    }
    for p in rect(x0 + UPPER - h, x0 + UPPER + BOX_FORE) {
        positions.push(fore.apply(p));
    }
    let triangles = vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
    Mesh2 { positions, triangles }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
    }

    #[test]
    fn the_angle_curve_flexes_then_opens_past_straight() {
        assert_eq!(pose(0).elbow, ELBOW_START);
        assert!((pose(FLEX_END).elbow - ELBOW_FLEXED).abs() < 1e-12);
        assert!((pose(FRAMES - 1).elbow - ELBOW_END).abs() < 1e-12);
        for f in 1..=FLEX_END {
            assert!(pose(f).elbow > pose(f - 1).elbow, "flexing at frame {f}");
        }
        for f in FLEX_END + 1..FRAMES {
            assert!(pose(f).elbow < pose(f - 1).elbow, "opening at frame {f}");
        }
        // The easing is symmetric: halfway in time is halfway in angle.
        assert!((ease(0.5) - 0.5).abs() < 1e-15);
        // Never stalls: every frame turns the elbow by at least 0.5°.
        for f in 1..FRAMES {
            assert!((pose(f).elbow - pose(f - 1).elbow).abs() > 0.5f64.to_radians(), "frame {f}");
        }
        for f in 0..FRAMES {
            assert!((pose(f).wrist - WRIST_RATIO * pose(f).elbow).abs() < 1e-15);
        }
    }

    #[test]
    fn weights_are_a_partition_of_unity_and_rigid_away_from_joints() {
        for i in 0..=400 {
            let s = (UPPER + FORE + HAND) * i as f64 / 400.0;
            let w = arm_weights(s);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12 && w.iter().all(|&v| v >= 0.0), "s = {s}");
        }
        assert_eq!(arm_weights(UPPER - BLEND - 0.1), [1.0, 0.0, 0.0]);
        assert_eq!(arm_weights(UPPER + BLEND + 0.1), [0.0, 1.0, 0.0]);
        assert_eq!(arm_weights(UPPER + FORE + BLEND + 0.1), [0.0, 0.0, 1.0]);
        // Exactly at a joint the two bones share the vertex.
        assert!((arm_weights(UPPER)[0] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn the_posed_rigs_bend_by_the_joint_angle() {
        for f in [0, 37, FLEX_END, 160, FRAMES - 1] {
            let p = pose(f);
            let b = boxes(p);
            // Second box: its far edge direction is the elbow angle (y down, so flexing goes up).
            let (a, c) = (b.positions[4], b.positions[5]);
            let angle = (-(c[1] - a[1])).atan2(c[0] - a[0]);
            assert!((angle - p.elbow).abs() < 1e-9, "frame {f}: {angle} vs {}", p.elbow);
            // Rigid: lengths are kept.
            assert!((dist(a, c) - (BOX_FORE + BOX_HALF_HEIGHT)).abs() < 1e-9);
            // The arm: the fingertip centre is where the bone chain puts it.
            let arm = arm(p);
            let n = arm.positions.len();
            let tip = [
                (arm.positions[n - 1][0] + arm.positions[n - 2][0]) / 2.0,
                (arm.positions[n - 1][1] + arm.positions[n - 2][1]) / 2.0,
            ];
            let elbow = [SHOULDER[0] + UPPER, SHOULDER[1]];
            let wrist = [elbow[0] + FORE * p.elbow.cos(), elbow[1] - FORE * p.elbow.sin()];
            let hand = p.elbow + p.wrist;
            let want = [wrist[0] + HAND * hand.cos(), wrist[1] - HAND * hand.sin()];
            assert!(dist(tip, want) < 1e-9, "frame {f}: tip {tip:?} vs {want:?}");
            // The shoulder end does not move.
            assert!(dist(arm.positions[0], [SHOULDER[0], SHOULDER[1] - arm_half_width(0.0)]) < 1e-12);
        }
    }

    #[test]
    fn every_pose_stays_on_the_canvas() {
        for f in 0..FRAMES {
            for mesh in [arm(pose(f)), boxes(pose(f))] {
                for p in &mesh.positions {
                    assert!(p[0] >= 0.0 && p[0] <= CANVAS && p[1] >= 0.0 && p[1] <= CANVAS, "frame {f}: {p:?}");
                }
            }
        }
    }
}
