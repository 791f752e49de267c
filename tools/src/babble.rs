//! The babbling protocol: which poses the arm visits and which joint perturbations it makes.
//!
//! Owns: the protocol settings (TOML `[protocol]`, with the thesis defaults: per zone a
//! 3×3×3 grid of shoulder/elbow/wrist-pitch angles at the zone's waist angle, 10 uniform
//! random perturbations of joints 2, 3, 4 per pose, ±3°; the joint-1 sweep with the object
//! held at the tool point at a few arm poses), their validation against the joint limits,
//! and the seeded, reproducible plan.
//! Never: moves anything or talks to hardware: it only plans. Perturbations are rounded to
//! the command language's 0.01°; the executor (collect) rounds them again to the arm's MJ
//! resolution (`motion.mj_decimals`) and records what it sent.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

/// Zone thresholds of the thesis (Fig. 5.5): zone 1 θ1 < −5°, zone 2 −5..5°, zone 3 > 5°.
pub const ZONE_EDGES_DEG: (f64, f64) = (-5.0, 5.0);

/// The zone (1, 2, 3) of a waist angle.
pub fn zone_of(theta1: f64) -> u8 {
    if theta1 < ZONE_EDGES_DEG.0 {
        1
    } else if theta1 <= ZONE_EDGES_DEG.1 {
        2
    } else {
        3
    }
}

/// `[protocol]` of the collect configuration.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtocolConfig {
    /// Protocol name; only `thesis` exists.
    pub name: String,
    /// Zones to collect (1, 2, 3).
    pub zones: Vec<u8>,
    /// Waist angle (θ1) of each zone's poses, one per zone 1, 2, 3.
    pub zone_w_deg: [f64; 3],
    /// Grid of shoulder angles.
    pub s_deg: Vec<f64>,
    /// Grid of elbow angles.
    pub e_deg: Vec<f64>,
    /// Grid of wrist pitch angles.
    pub p_deg: Vec<f64>,
    /// Random perturbations per pose.
    pub perturbations: usize,
    /// Perturbations of joints 2, 3, 4 are uniform in ±this (degrees).
    pub perturbation_deg: f64,
    /// Per-joint factor on `perturbation_deg` for joints 2, 3, 4 (default 1, 1, 1). The wanted
    /// image displacement has 2 degrees of freedom and joints 2–4 are 3: perturbing the
    /// wrist less makes its net learn small corrections instead of the mean of a null space.
    pub perturbation_joint_scale: [f64; 3],
    /// Seed of the perturbations.
    pub seed: u64,
    /// The joint-1 sweep.
    pub plane: PlaneSweepConfig,
}

/// `[protocol.plane]`: the joint-1 data, object held at the tool point.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlaneSweepConfig {
    /// Collect joint-1 data at all.
    pub enabled: bool,
    /// Arm poses (S, E, P degrees) at which joint 1 is swept.
    pub poses: Vec<[f64; 3]>,
    pub w_min_deg: f64,
    pub w_max_deg: f64,
    pub w_step_deg: f64,
    /// Before the held sweeps, the same sweeps with the gripper open and no object in it (on
    /// the real arm: the cube kept out of view until GC): the effector's blob at each pose,
    /// which is where and how large the effector is when the tool point is at the held
    /// object's centre. `train` fits the depth goal and the image offset from these pairs.
    pub effector_pass: bool,
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        ProtocolConfig {
            name: "thesis".into(),
            zones: vec![1, 2, 3],
            zone_w_deg: [-15.0, 0.0, 15.0],
            s_deg: vec![50.0, 65.0, 80.0],
            e_deg: vec![80.0, 95.0, 110.0],
            p_deg: vec![-15.0, 0.0, 15.0],
            perturbations: 10,
            perturbation_deg: 3.0,
            perturbation_joint_scale: [1.0; 3],
            seed: 1,
            plane: PlaneSweepConfig::default(),
        }
    }
}

impl Default for PlaneSweepConfig {
    fn default() -> Self {
        // Tool point about 100 mm above the table plane at reaches of 330, 390 and 450 mm
        // (the default cube is at 390 mm), so the held object sweeps the depths at which the
        // object is met at run time.
        PlaneSweepConfig {
            enabled: true,
            poses: vec![[81.5, 103.0, 0.0], [82.0, 95.5, 0.0], [84.0, 86.5, 0.0]],
            w_min_deg: -30.0,
            w_max_deg: 30.0,
            w_step_deg: 1.0,
            effector_pass: true,
        }
    }
}

/// A pose with its planned perturbations (joints 2, 3, 4, degrees, multiples of 0.01).
#[derive(Clone, Debug, PartialEq)]
pub struct PosePlan {
    pub zone: u8,
    /// W, S, E, P (degrees).
    pub pose: [f64; 4],
    pub perturbations: Vec<[f64; 3]>,
}

/// One joint-1 sweep: the arm pose and the waist angles visited, in order.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPlan {
    /// S, E, P (degrees).
    pub arm: [f64; 3],
    pub w_deg: Vec<f64>,
}

/// The whole plan.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    pub poses: Vec<PosePlan>,
    pub sweeps: Vec<SweepPlan>,
    /// The sweeps are visited twice: first with the gripper open (the effector alone).
    pub effector_pass: bool,
}

impl Plan {
    /// Moves the plan makes, for progress bars (approach: out and back; sweeps: one per
    /// waist angle).
    pub fn steps(&self) -> u64 {
        let a: usize = self.poses.iter().map(|p| p.perturbations.len()).sum();
        let s: usize = self.sweeps.iter().map(|s| s.w_deg.len()).sum();
        let passes = if self.effector_pass { 2 } else { 1 };
        (a + passes * s) as u64
    }
}

/// Joint windows the plan must stay inside (W, S, E, P, degrees, limits minus margin).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Windows {
    pub min: [f64; 4],
    pub max: [f64; 4],
}

fn round_centi(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

/// Checks the settings and builds the plan; errors name the setting (`protocol.…`).
pub fn plan(cfg: &ProtocolConfig, windows: &Windows) -> Result<Plan, String> {
    if cfg.name != "thesis" {
        return Err(format!(
            "protocol.name: unknown protocol `{}` (known: thesis)",
            cfg.name
        ));
    }
    let finite_list = |name: &str, v: &[f64]| -> Result<(), String> {
        if v.is_empty() {
            return Err(format!("protocol.{name}: must not be empty"));
        }
        match v.iter().find(|x| !x.is_finite()) {
            Some(x) => Err(format!("protocol.{name}: {x} is not a finite angle")),
            None => Ok(()),
        }
    };
    finite_list("s_deg", &cfg.s_deg)?;
    finite_list("e_deg", &cfg.e_deg)?;
    finite_list("p_deg", &cfg.p_deg)?;
    finite_list("zone_w_deg", &cfg.zone_w_deg)?;
    if !(cfg.perturbation_deg.is_finite() && cfg.perturbation_deg > 0.0) {
        return Err(format!(
            "protocol.perturbation_deg: must be a finite angle > 0, got {}",
            cfg.perturbation_deg
        ));
    }
    if let Some(j) = cfg
        .perturbation_joint_scale
        .iter()
        .position(|k| !(k.is_finite() && (0.0..=1.0).contains(k)))
    {
        return Err(format!(
            "protocol.perturbation_joint_scale[{j}]: must be in 0..=1, got {}",
            cfg.perturbation_joint_scale[j]
        ));
    }
    if cfg.perturbations == 0 || cfg.perturbations > 10_000 {
        return Err(format!(
            "protocol.perturbations: must be 1..=10000, got {}",
            cfg.perturbations
        ));
    }
    if cfg.zones.is_empty() {
        return Err("protocol.zones: must not be empty".into());
    }
    for (i, w) in cfg.zone_w_deg.iter().enumerate() {
        if zone_of(*w) as usize != i + 1 {
            return Err(format!(
                "protocol.zone_w_deg[{i}]: {w}° is not in zone {} (zone 1 < −5°, zone 2 −5..5°, zone 3 > 5°)",
                i + 1
            ));
        }
    }
    let inside = |what: String, j: usize, v: f64, margin: f64| -> Result<(), String> {
        let names = ["W", "S", "E", "P"];
        if v - margin < windows.min[j] || v + margin > windows.max[j] {
            Err(format!(
                "{what}: {} = {v}°{} leaves the joint window {}..{}°",
                names[j],
                if margin > 0.0 {
                    format!(" ± {margin}° of perturbation")
                } else {
                    String::new()
                },
                windows.min[j],
                windows.max[j]
            ))
        } else {
            Ok(())
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let r = cfg.perturbation_deg;
    let mut poses = Vec::new();
    let mut seen = [false; 3];
    for &zone in &cfg.zones {
        if !(1..=3).contains(&zone) {
            return Err(format!(
                "protocol.zones: zone {zone} does not exist (1, 2, 3)"
            ));
        }
        if std::mem::replace(&mut seen[zone as usize - 1], true) {
            return Err(format!("protocol.zones: zone {zone} is listed twice"));
        }
        let w = cfg.zone_w_deg[zone as usize - 1];
        inside(format!("protocol.zone_w_deg[{}]", zone - 1), 0, w, 0.0)?;
        for &s in &cfg.s_deg {
            inside("protocol.s_deg".into(), 1, s, r)?;
            for &e in &cfg.e_deg {
                inside("protocol.e_deg".into(), 2, e, r)?;
                for &p in &cfg.p_deg {
                    inside("protocol.p_deg".into(), 3, p, r)?;
                    let perturbations = (0..cfg.perturbations)
                        .map(|_| {
                            core::array::from_fn(|j| {
                                let rj = r * cfg.perturbation_joint_scale[j];
                                round_centi(rng.gen_range(-rj..=rj))
                            })
                        })
                        .collect();
                    poses.push(PosePlan {
                        zone,
                        pose: [w, s, e, p],
                        perturbations,
                    });
                }
            }
        }
    }
    let mut sweeps = Vec::new();
    let pl = &cfg.plane;
    if pl.enabled {
        if !(pl.w_step_deg.is_finite() && pl.w_step_deg >= 0.01) {
            return Err(format!(
                "protocol.plane.w_step_deg: must be ≥ 0.01°, got {}",
                pl.w_step_deg
            ));
        }
        if !(pl.w_min_deg.is_finite() && pl.w_max_deg.is_finite() && pl.w_min_deg < pl.w_max_deg) {
            return Err(format!(
                "protocol.plane: w_min_deg {} must be below w_max_deg {}",
                pl.w_min_deg, pl.w_max_deg
            ));
        }
        if pl.poses.is_empty() {
            return Err("protocol.plane.poses: must not be empty (or set enabled = false)".into());
        }
        inside("protocol.plane.w_min_deg".into(), 0, pl.w_min_deg, 0.0)?;
        inside("protocol.plane.w_max_deg".into(), 0, pl.w_max_deg, 0.0)?;
        let count = ((pl.w_max_deg - pl.w_min_deg) / pl.w_step_deg + 1e-9).floor() as usize + 1;
        if count > 100_000 {
            return Err("protocol.plane: the sweep has more than 100000 angles".into());
        }
        let w_deg: Vec<f64> = (0..count)
            .map(|k| round_centi(pl.w_min_deg + k as f64 * pl.w_step_deg))
            .collect();
        for (i, arm) in pl.poses.iter().enumerate() {
            for (j, v) in arm.iter().enumerate() {
                inside(format!("protocol.plane.poses[{i}]"), j + 1, *v, 0.0)?;
            }
            sweeps.push(SweepPlan {
                arm: *arm,
                w_deg: w_deg.clone(),
            });
        }
    }
    Ok(Plan {
        poses,
        sweeps,
        effector_pass: pl.enabled && pl.effector_pass,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const WIDE: Windows = Windows {
        min: [-160.0, -180.0, 0.0, -120.0],
        max: [160.0, 180.0, 135.0, 120.0],
    };

    #[test]
    fn thesis_plan_has_27_poses_of_10_per_zone() {
        let p = plan(&ProtocolConfig::default(), &WIDE).unwrap();
        assert_eq!(p.poses.len(), 81);
        assert!(p.poses.iter().all(|q| q.perturbations.len() == 10));
        assert_eq!(p.poses.iter().filter(|q| q.zone == 2).count(), 27);
        assert_eq!(p.poses[27].pose, [0.0, 50.0, 80.0, -15.0]);
        for q in &p.poses {
            for d in q.perturbations.iter().flatten() {
                assert!(d.abs() <= 3.0);
                assert_eq!((d * 100.0).round() / 100.0, *d);
            }
        }
        assert_eq!(p.sweeps.len(), 3);
        assert_eq!(p.sweeps[0].w_deg.len(), 61);
        assert_eq!(p.sweeps[0].w_deg[60], 30.0);
        // The sweeps twice: the effector pass, then the object held.
        assert_eq!(p.steps(), 810 + 2 * 183);
    }

    #[test]
    fn plan_is_seeded() {
        let a = plan(&ProtocolConfig::default(), &WIDE).unwrap();
        let b = plan(&ProtocolConfig::default(), &WIDE).unwrap();
        let c = plan(
            &ProtocolConfig {
                seed: 2,
                ..ProtocolConfig::default()
            },
            &WIDE,
        )
        .unwrap();
        assert_eq!(a, b);
        assert_ne!(a.poses[0].perturbations, c.poses[0].perturbations);
        // The per-joint scale bounds each joint's perturbations.
        let wrist = plan(
            &ProtocolConfig {
                perturbation_joint_scale: [1.0, 1.0, 0.2],
                ..ProtocolConfig::default()
            },
            &WIDE,
        )
        .unwrap();
        let all = wrist.poses.iter().flat_map(|p| p.perturbations.iter());
        assert!(all.clone().all(|d| d[2].abs() <= 0.6 + 1e-9));
        assert!(all.clone().any(|d| d[0].abs() > 1.0));
    }

    #[test]
    fn bad_settings_name_the_key() {
        let bad = |c: ProtocolConfig| plan(&c, &WIDE).unwrap_err();
        let d = ProtocolConfig::default;
        assert!(bad(ProtocolConfig {
            name: "x".into(),
            ..d()
        })
        .starts_with("protocol.name"));
        assert!(bad(ProtocolConfig {
            zones: vec![4],
            ..d()
        })
        .starts_with("protocol.zones"));
        assert!(bad(ProtocolConfig {
            zone_w_deg: [0.0, 0.0, 15.0],
            ..d()
        })
        .starts_with("protocol.zone_w_deg[0]"));
        assert!(bad(ProtocolConfig {
            perturbation_deg: f64::NAN,
            ..d()
        })
        .starts_with("protocol.perturbation_deg"));
        assert!(bad(ProtocolConfig {
            perturbation_joint_scale: [1.0, 1.5, 0.2],
            ..d()
        })
        .starts_with("protocol.perturbation_joint_scale[1]"));
        let e = bad(ProtocolConfig {
            e_deg: vec![134.0],
            ..d()
        });
        assert!(e.starts_with("protocol.e_deg: E = 134°"), "{e}");
    }

    #[test]
    fn zones_follow_the_thesis_edges() {
        assert_eq!(zone_of(-5.01), 1);
        assert_eq!(zone_of(-5.0), 2);
        assert_eq!(zone_of(5.0), 2);
        assert_eq!(zone_of(5.01), 3);
    }
}
