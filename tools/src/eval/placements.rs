//! The camera placements of `servo-tools eval --camera FILE | --cameras N`: the camera file
//! (its schema, reading and checks) and the seeded random placements ([`DISTRIBUTION`] says
//! them in words; the markdown quotes it).
//!
//! Owns: the placement ranges (distance, azimuth and elevation around the look-at point,
//! the look-at point on the work area, the focal length), the keep rule ([`in_view`]: the
//! work area, the fixed mark and the start pose seen, large enough to segment) and the
//! seeding (placement i draws from its own ChaCha8 stream).
//! Never: re-learns or runs anything (that is `relearn` and `per_placement`), or draws from
//! anything but the seed.
//!
//! # The camera file
//! A TOML document with one `[camera]` table, the schema of the rig's `[camera]` section
//! (`servo_hal::sim::camera::Camera`), i.e. of collect's `[rig.camera]` and the firmware's
//! `[sim.rig.camera]`: a lab copies the same table into all three places. Keys omitted take
//! the thesis camera's values; any other top-level key is refused by name.
//! ```toml
//! [camera]
//! rotation = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]  # rows: x_c, y_c, z_c
//! position = [350.0, 700.0, 0.0]                                   # mm, arm base frame
//! fx = 400.0
//! fy = 400.0
//! cx = 320.0
//! cy = 240.0
//! width = 640
//! height = 480
//! ```

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use servo::perception::DEFAULT_MIN_AREA;
use servo_hal::sim::camera::{Camera, LookAt};
use servo_hal::sim::config::{ConfigError, RigConfig};
use servo_hal::sim::kinematics::{tool_point, START_POSE};
use servo_hal::sim::scene::{Scene, SceneConfig, SceneMarker};
use std::path::Path;

/// The documented placement distribution (also written into the markdown).
pub const DISTRIBUTION: &str = "\
Camera placements: placement i draws from its own ChaCha8 stream (seed, stream = i). The \
look-at point is uniform on the work area, x in [330, 470], y in [-60, 60], z in [-60, 60] mm \
(the thesis camera looks at (350, 0, 0)); the camera stands at distance uniform in [600, 900] \
mm from it, azimuth (from +X towards +Y, about the vertical through the look-at point) uniform \
in [60, 120] deg and elevation uniform in [0, 30] deg (the thesis camera: 700 mm, 90 deg, 0 \
deg: on the arm's +Y side, roughly perpendicular to its XZ plane, as the thesis places it); \
image rows level; focal length fx = fy uniform in [320, 520] px, principal point (320, 240), \
640x480. Kept when the work area (the 40 mm cube at reach 330 and 480 mm, waist -25, 0 and \
25 deg, bottom and top corners of its centre column) projects 40 px or more inside the image \
border, the fixed mark's centre 40 px inside, the tool point at the thesis start pose \
W,S,E,P,R = 0,30,90,0,0 30 px inside (as the thesis camera sees it), and the cube (at every \
work-area point), the fixed mark and the effector disc (at the start pose) each cover 4 x the \
perception's minimum blob area or more; otherwise redrawn from the same stream (at most 10000 \
draws).";

/// One camera placement and where it came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// 1-based, as the tables number them.
    pub index: usize,
    pub camera: Camera,
    /// The drawn look-at parameters; `None` for a camera file.
    pub drawn: Option<Drawn>,
}

/// The parameters of a drawn placement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drawn {
    pub look: LookAt,
    pub distance_mm: f64,
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
}

const LOOK_AT_MM: [(f64, f64); 3] = [(330.0, 470.0), (-60.0, 60.0), (-60.0, 60.0)];
const DISTANCE_MM: (f64, f64) = (600.0, 900.0);
const AZIMUTH_DEG: (f64, f64) = (60.0, 120.0);
const ELEVATION_DEG: (f64, f64) = (0.0, 30.0);
const FOCAL_PX: (f64, f64) = (320.0, 520.0);

fn round_to(v: f64, step: f64) -> f64 {
    (v / step).round() * step
}

/// The work area points that must be seen: cube centre columns at reach 330 / 480 mm,
/// waist −25 / 0 / 25°, bottom (table) and top of the cube.
fn work_area() -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    for reach in [330.0f64, 480.0] {
        for w in [-25.0f64, 0.0, 25.0] {
            let t = w.to_radians();
            for z in [-146.0, -106.0] {
                out.push([reach * t.cos(), reach * t.sin(), z]);
            }
        }
    }
    out
}

fn inside(camera: &Camera, q: [f64; 3], margin: f64) -> bool {
    q[0] >= margin
        && q[1] >= margin
        && q[0] <= f64::from(camera.width) - margin
        && q[1] <= f64::from(camera.height) - margin
}

/// Why `camera` does not see what the episodes need (the keep rule of [`DISTRIBUTION`]), or
/// `None` when it does.
pub fn not_in_view(camera: &Camera) -> Option<String> {
    let min_area = 4.0 * f64::from(DEFAULT_MIN_AREA);
    let p = |x: [f64; 3]| format!("({:.0}, {:.0}, {:.0})", x[0], x[1], x[2]);
    for point in work_area() {
        match camera.project(point) {
            Some(q) if inside(camera, q, 40.0) => {}
            _ => return Some(format!("the work area point {} is not in view", p(point))),
        }
        if point[2] > -146.0 {
            continue;
        }
        let mut scene = SceneConfig::default();
        scene.object.centre = [point[0], point[1], -126.0];
        let area = Scene::new(*camera, scene)
            .ok()
            .and_then(|s| s.expected_blob(SceneMarker::Object, [0.0; 3]))
            .map_or(0.0, |b| b.area);
        if area < min_area {
            return Some(format!(
                "the cube at {} covers {area:.0} px² (< {min_area})",
                p(scene.object.centre)
            ));
        }
    }
    let Ok(scene) = Scene::new(*camera, SceneConfig::default()) else {
        return Some("the scene cannot be seen through this camera".into());
    };
    let fixed = SceneConfig::default().fixed_mark.centre;
    match camera.project(fixed) {
        Some(q) if inside(camera, q, 40.0) => {}
        _ => return Some(format!("the fixed mark at {} is not in view", p(fixed))),
    }
    let area = scene
        .expected_blob(SceneMarker::Fixed, [0.0; 3])
        .map_or(0.0, |b| b.area);
    if area < min_area {
        return Some(format!(
            "the fixed mark covers {area:.0} px² (< {min_area})"
        ));
    }
    let tp = tool_point(&START_POSE);
    match camera.project(tp) {
        Some(q) if inside(camera, q, 30.0) => {}
        _ => {
            return Some(format!(
                "the tool point at the start pose 0,30,90,0,0, {}, is not in view",
                p(tp)
            ))
        }
    }
    let area = scene
        .expected_blob(SceneMarker::Effector, tool_point(&START_POSE))
        .map_or(0.0, |b| b.area);
    if area < min_area {
        return Some(format!(
            "the effector disc at the start pose covers {area:.0} px² (< {min_area})"
        ));
    }
    None
}

/// The `n` random placements of `seed` (see [`DISTRIBUTION`]); placement i does not depend
/// on how many are drawn.
pub fn draw(n: usize, seed: u64) -> Result<Vec<Placement>, String> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(i as u64);
        let mut found = None;
        for _ in 0..10_000 {
            let target = LOOK_AT_MM.map(|(lo, hi)| round_to(rng.gen_range(lo..=hi), 1.0));
            let distance_mm = round_to(rng.gen_range(DISTANCE_MM.0..=DISTANCE_MM.1), 1.0);
            let azimuth_deg = round_to(rng.gen_range(AZIMUTH_DEG.0..=AZIMUTH_DEG.1), 0.1);
            let elevation_deg = round_to(rng.gen_range(ELEVATION_DEG.0..=ELEVATION_DEG.1), 0.1);
            let focal_px = round_to(rng.gen_range(FOCAL_PX.0..=FOCAL_PX.1), 1.0);
            let (a, e) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
            let position = [
                target[0] + distance_mm * e.cos() * a.cos(),
                target[1] + distance_mm * e.cos() * a.sin(),
                target[2] + distance_mm * e.sin(),
            ];
            let look = LookAt {
                position,
                target,
                focal_px,
            };
            let Ok(camera) = Camera::looking_at(&look) else {
                continue;
            };
            if not_in_view(&camera).is_none() {
                found = Some(Placement {
                    index: i + 1,
                    camera,
                    drawn: Some(Drawn {
                        look,
                        distance_mm,
                        azimuth_deg,
                        elevation_deg,
                    }),
                });
                break;
            }
        }
        out.push(found.ok_or_else(|| format!("camera placement {}: none kept", i + 1))?);
    }
    Ok(out)
}

/// Reads a camera file (see the module doc): errors name the file and the key.
pub fn read_camera_file(path: &Path) -> Result<Camera, String> {
    let text = servo::files::read_text(path, servo::files::CONFIG)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    parse_camera(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// A camera file's text → the camera, validated by the rig's own parser and checked against
/// the keep rule (a camera that cannot see the work area is refused, saying what it misses).
pub fn parse_camera(text: &str) -> Result<Camera, String> {
    let doc: toml::Table = toml::from_str(text).map_err(|e| e.to_string().trim().to_string())?;
    if let Some(k) = doc.keys().find(|k| k.as_str() != "camera") {
        return Err(format!(
            "`{k}`: unknown key (a camera file holds one [camera] table)"
        ));
    }
    match doc.get("camera") {
        Some(toml::Value::Table(_)) => {}
        Some(_) => return Err("`camera`: must be a table ([camera])".into()),
        None => return Err("no [camera] table".into()),
    }
    let rig = RigConfig::from_toml_str(text).map_err(|e| match e {
        ConfigError::Invalid { key, problem } => format!("`{key}` {problem}"),
        ConfigError::Parse { message } => message.trim().to_string(),
    })?;
    if let Some(why) = not_in_view(&rig.camera) {
        return Err(format!("[camera]: {why}"));
    }
    Ok(rig.camera)
}

/// The placement as a camera file's text (what `--camera` reads back).
pub fn camera_toml(camera: &Camera) -> String {
    #[derive(serde::Serialize)]
    struct File<'a> {
        camera: &'a Camera,
    }
    toml::to_string(&File { camera }).unwrap_or_else(|e| format!("# cannot write: {e}\n"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thesis_camera_passes_the_keep_rule() {
        assert_eq!(not_in_view(&Camera::thesis()), None);
        let mut far = Camera::thesis();
        far.position[1] = 3000.0;
        assert!(not_in_view(&far).unwrap().contains("covers"), "{far:?}");
        let mut aside = Camera::thesis();
        aside.position[0] = 1500.0;
        assert!(not_in_view(&aside).unwrap().contains("not in view"));
    }

    #[test]
    fn placements_are_seeded_prefix_stable_in_range_and_kept() {
        let a = draw(4, 3).unwrap();
        assert_eq!(a, draw(4, 3).unwrap());
        assert_eq!(a[..2], draw(2, 3).unwrap()[..]);
        assert_ne!(a, draw(4, 4).unwrap());
        for p in &a {
            let d = p.drawn.unwrap();
            assert!((DISTANCE_MM.0..=DISTANCE_MM.1).contains(&d.distance_mm));
            assert!((AZIMUTH_DEG.0..=AZIMUTH_DEG.1).contains(&d.azimuth_deg));
            assert!((ELEVATION_DEG.0..=ELEVATION_DEG.1).contains(&d.elevation_deg));
            assert!((FOCAL_PX.0..=FOCAL_PX.1).contains(&d.look.focal_px));
            for (k, (lo, hi)) in LOOK_AT_MM.iter().enumerate() {
                assert!((*lo..=*hi).contains(&d.look.target[k]));
            }
            assert_eq!(not_in_view(&p.camera), None);
            // The look-at point is at the image centre.
            let q = p.camera.project(d.look.target).unwrap();
            assert!((q[0] - 320.0).abs() < 1e-6 && (q[1] - 240.0).abs() < 1e-6);
            // Written as a camera file, it reads back the same.
            assert_eq!(parse_camera(&camera_toml(&p.camera)).unwrap(), p.camera);
        }
    }

    #[test]
    fn camera_file_errors_name_the_key() {
        assert_eq!(parse_camera("[camera]\n").unwrap(), Camera::thesis());
        let err = |text: &str| parse_camera(text).unwrap_err();
        assert!(err("[camera]\nfx = -1.0\n").contains("`camera.fx`"));
        assert!(err("[camera]\nfy = nan\n").contains("`camera.fy`"));
        assert!(err("[camera]\nwidth = 641\n").contains("`camera.width`"));
        assert!(err("[camera]\nposition = [350.0, inf, 0.0]\n").contains("`camera.position`"));
        assert!(
            err("[camera]\nrotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]]\n")
                .contains("`camera.rotation`")
        );
        assert!(err("[camera]\nfocal = 400.0\n").contains("focal"));
        assert!(err("[camera]\nfx = \"400\"\n").contains("fx"));
        assert!(err("seed = 3\n[camera]\n").contains("`seed`"));
        assert!(err("camera = 3\n").contains("must be a table"));
        assert!(err("").contains("no [camera] table"));
        // Valid, but it looks away from the work area.
        let away = "[camera]\nrotation = [[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]\n";
        assert!(err(away).contains("not in view"), "{}", err(away));
    }
}
