//! The episode distribution of `servo-tools eval` ([`DISTRIBUTION`] says it in words, and
//! the markdown quotes it): seeded random cube targets per zone and start poses, each kept
//! only when it is in view, clear of the other markers and reachable.
//!
//! Owns: the ranges, the keep rules, the reachability check ([`reachable`]: damped least
//! squares inside the joint windows) and the seeding (episode i draws from its own ChaCha8
//! stream, so it does not depend on how many episodes are drawn).
//! Never: runs an episode, or draws from anything but the seed (no time, no thread count).

use crate::episode::SimSetup;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use servo::control::ControlSettings;
use servo_hal::sim::camera::Camera;
use servo_hal::sim::kinematics::{tool_point, Joints};
use servo_hal::sim::scene::{Scene, SceneConfig, SceneMarker};

/// The documented episode distribution (also written into the markdown).
pub const DISTRIBUTION: &str = "\
Targets: episode i is in zone (i mod 3) + 1; waist angle θ = atan2(y, x) of the cube uniform in \
[-35, -5) deg (zone 1), [-5, 5] (zone 2) or (5, 35] (zone 3); reach sqrt(x² + y²) uniform in \
[300, 560] mm; the 40 mm cube stands on the table (centre z = -126 mm). Kept when the cube is \
in view 40 px inside the image border, 50 px or more from the fixed mark in the image, and the \
tool point can reach the cube centre with joints inside the limits minus margin (numerical IK). \
Start poses: W uniform [-10, 10], S [15, 45], E [70, 110], P [-20, 20] deg, R = 0, at 0.01 deg; \
kept when the effector disc is in view 30 px inside the border at the start pose (nothing is \
assumed about where the joint-1 step takes it: keeping it in view is the controller's job), \
the tool point is 50 mm or more above the table, and the disc is 60 px or more from the cube and \
40 px from the fixed mark in the image. Each episode draws from its own ChaCha8 stream (seed, stream = episode index); \
renderer noise seed = seed * 1000003 + index.";

/// One random episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeSpec {
    pub index: usize,
    /// 1, 2, 3.
    pub zone: u8,
    pub setup: SimSetup,
}

const REACH_MM: (f64, f64) = (300.0, 560.0);
const CUBE_Z_MM: f64 = -126.0;
const ZONE_THETA_DEG: [(f64, f64); 3] = [(-35.0, -5.0), (-5.0, 5.0), (5.0, 35.0)];

/// The zone (1, 2, 3) of a cube by its waist angle, with the rules of [`DISTRIBUTION`] (the
/// edges ±5° belong to zone 2).
pub fn zone_of(cube: [f64; 3]) -> u8 {
    let theta = libm::atan2(cube[1], cube[0]).to_degrees();
    if theta < ZONE_THETA_DEG[1].0 {
        1
    } else if theta > ZONE_THETA_DEG[1].1 {
        3
    } else {
        2
    }
}

fn round_centi(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

/// Joint windows (limits minus margin) of the settings, degrees.
fn windows(settings: &ControlSettings) -> [(f64, f64); 5] {
    let m = f64::from(settings.joint_margin_deg);
    settings
        .joint_limits_deg
        .map(|(lo, hi)| (f64::from(lo) + m, f64::from(hi) - m))
}

/// Whether the tool point can reach `target` with joints inside `win` (damped least squares
/// on S, E, P with W pointing at the target, from a few seeds).
pub fn reachable(target: [f64; 3], win: &[(f64, f64); 5]) -> bool {
    let w = libm::atan2(target[1], target[0]).to_degrees();
    if w < win[0].0 || w > win[0].1 {
        return false;
    }
    for seed in [[60.0, 100.0, 0.0], [80.0, 80.0, 30.0], [40.0, 120.0, -30.0]] {
        let mut q = seed;
        for _ in 0..200 {
            let joints = |q: &[f64; 3]| -> Joints { [w, q[0], q[1], q[2], 0.0] };
            let p = tool_point(&joints(&q));
            let r = [target[0] - p[0], target[1] - p[1], target[2] - p[2]];
            let err = libm::sqrt(r.iter().map(|v| v * v).sum::<f64>());
            if err < 1.0 {
                return true;
            }
            // Numerical Jacobian (3×3, mm/deg), then a damped step.
            let mut jac = [[0.0; 3]; 3];
            for k in 0..3 {
                let mut qp = q;
                qp[k] += 0.01;
                let pp = tool_point(&joints(&qp));
                for i in 0..3 {
                    jac[i][k] = (pp[i] - p[i]) / 0.01;
                }
            }
            // (JᵀJ + λI) dq = Jᵀ r
            let lambda = 1.0;
            let mut a = [[0.0; 3]; 3];
            let mut b = [0.0; 3];
            for i in 0..3 {
                for k in 0..3 {
                    a[i][k] = (0..3).map(|m| jac[m][i] * jac[m][k]).sum::<f64>();
                }
                a[i][i] += lambda;
                b[i] = (0..3).map(|m| jac[m][i] * r[m]).sum::<f64>();
            }
            let Some(dq) = solve3(a, b) else { break };
            for k in 0..3 {
                let (lo, hi) = win[k + 1];
                q[k] = (q[k] + dq[k].clamp(-10.0, 10.0)).clamp(lo, hi);
            }
        }
    }
    false
}

fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&a);
    if !(d.is_finite() && d.abs() > 1e-12) {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut m = a;
        for i in 0..3 {
            m[i][k] = b[i];
        }
        *xk = det(&m) / d;
    }
    Some(x)
}

fn in_view(camera: &Camera, u: f64, v: f64, margin: f64) -> bool {
    u >= margin
        && v >= margin
        && u <= f64::from(camera.width) - margin
        && v <= f64::from(camera.height) - margin
}

/// The random episodes of `seed` (see [`DISTRIBUTION`]).
pub fn episodes(
    n: usize,
    seed: u64,
    settings: &ControlSettings,
    camera: &Camera,
) -> Result<Vec<EpisodeSpec>, String> {
    let camera = *camera;
    let win = windows(settings);
    let fixed = Scene::new(camera, SceneConfig::default())
        .map_err(|e| format!("scene: {e:?}"))?
        .expected_blob(SceneMarker::Fixed, [0.0; 3])
        .ok_or("the fixed mark is not in view")?;
    let mut out = Vec::with_capacity(n);
    for index in 0..n {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(index as u64);
        let zone = (index % 3) as u8 + 1;
        let (t_lo, t_hi) = ZONE_THETA_DEG[usize::from(zone) - 1];
        let mut cube = None;
        for _ in 0..10_000 {
            let theta = rng.gen_range(t_lo..=t_hi);
            // The zone edges belong to zone 2 (−5 ≤ θ ≤ 5).
            if (zone == 1 && theta >= -5.0) || (zone == 3 && theta <= 5.0) {
                continue;
            }
            let reach = rng.gen_range(REACH_MM.0..=REACH_MM.1);
            let t = theta.to_radians();
            let c = [
                round_centi(reach * libm::cos(t)),
                round_centi(reach * libm::sin(t)),
                CUBE_Z_MM,
            ];
            let mut scene = SceneConfig::default();
            scene.object.centre = c;
            let Ok(scene) = Scene::new(camera, scene) else {
                continue;
            };
            let Some(outline) = scene.outline(SceneMarker::Object, [0.0; 3]) else {
                continue;
            };
            if !outline.iter().all(|p| in_view(&camera, p[0], p[1], 40.0)) {
                continue;
            }
            let Some(b) = scene.expected_blob(SceneMarker::Object, [0.0; 3]) else {
                continue;
            };
            if libm::hypot(b.u - fixed.u, b.v - fixed.v) < 50.0 || !reachable(c, &win) {
                continue;
            }
            cube = Some((c, [b.u, b.v]));
            break;
        }
        let (cube, cube_px) = cube.ok_or_else(|| format!("episode {index}: no target found"))?;
        let mut start = None;
        for _ in 0..10_000 {
            let j: Joints = [
                round_centi(rng.gen_range(-10.0..=10.0)),
                round_centi(rng.gen_range(15.0..=45.0)),
                round_centi(rng.gen_range(70.0..=110.0)),
                round_centi(rng.gen_range(-20.0..=20.0)),
                0.0,
            ];
            if tool_point(&j)[2] < -146.0 + 50.0 {
                continue;
            }
            let Some(q) = camera.project(tool_point(&j)) else {
                continue;
            };
            if !in_view(&camera, q[0], q[1], 30.0)
                || libm::hypot(q[0] - cube_px[0], q[1] - cube_px[1]) < 60.0
                || libm::hypot(q[0] - fixed.u, q[1] - fixed.v) < 40.0
            {
                continue;
            }
            start = Some(j);
            break;
        }
        let start = start.ok_or_else(|| format!("episode {index}: no start pose found"))?;
        out.push(EpisodeSpec {
            index,
            zone,
            setup: SimSetup {
                cube,
                start,
                seed: seed.wrapping_mul(1_000_003).wrapping_add(index as u64),
                camera,
                ..SimSetup::thesis(cube)
            },
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{self, THESIS_CUBE_A, THESIS_CUBE_B};

    #[test]
    fn episodes_are_seeded_spread_over_zones_and_prefix_stable() {
        let s = episode::control_settings(&SimSetup::thesis(THESIS_CUBE_A), 10.0);
        let cam = Camera::thesis();
        let a = episodes(9, 7, &s, &cam).unwrap();
        assert_eq!(a, episodes(9, 7, &s, &cam).unwrap());
        // Episode i does not depend on how many are drawn.
        assert_eq!(a[..4], episodes(4, 7, &s, &cam).unwrap()[..]);
        assert_ne!(a, episodes(9, 8, &s, &cam).unwrap());
        for e in &a {
            let theta = libm::atan2(e.setup.cube[1], e.setup.cube[0]).to_degrees();
            match e.zone {
                1 => assert!(theta < -5.0),
                2 => assert!((-5.0..=5.0).contains(&theta)),
                _ => assert!(theta > 5.0),
            }
            assert_eq!(e.setup.cube[2], CUBE_Z_MM);
            assert_eq!(zone_of(e.setup.cube), e.zone);
        }
    }

    #[test]
    fn reachability() {
        let s = episode::control_settings(&SimSetup::thesis(THESIS_CUBE_A), 10.0);
        let w = windows(&s);
        assert!(reachable(THESIS_CUBE_A, &w));
        assert!(reachable(THESIS_CUBE_B, &w));
        assert!(!reachable([1500.0, 0.0, -126.0], &w));
    }
}
