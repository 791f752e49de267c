//! The data file text of `servo-tools collect`: comment lines (the protocol's settings and
//! the source of the data), the header, and one row per sample.
//!
//! Owns: the text only; the columns and their format are `crate::dataset`'s (the trainer
//! reads the file back through it).
//! Never: writes a file (the command stages and commits it all or nothing) or puts anything
//! run-dependent beyond the source description into the text.

use super::config::CollectConfig;
use crate::dataset::{self, Sample};

/// The data file text: comments (settings, source), header, rows.
pub fn data_file_text(source: &str, cfg: &CollectConfig, samples: &[Sample]) -> String {
    let p = &cfg.protocol;
    let mut s = String::new();
    s.push_str("# servo-tools collect: babbling data (columns: see tools/src/dataset.rs)\n");
    s.push_str(&format!("# source: {source}\n"));
    s.push_str(&format!(
        "# protocol {}: zones {:?} at W {:?} deg; grid S {:?} x E {:?} x P {:?} deg; {} \
         perturbations of joints 2-4 uniform in +-{} deg x {:?} per pose; seed {}\n",
        p.name,
        p.zones,
        p.zone_w_deg,
        p.s_deg,
        p.e_deg,
        p.p_deg,
        p.perturbations,
        p.perturbation_deg,
        p.perturbation_joint_scale,
        p.seed
    ));
    if p.plane.enabled {
        s.push_str(&format!(
            "# plane: object held at the tool point (GC); W from {} to {} step {} deg at S,E,P {:?}{}\n",
            p.plane.w_min_deg,
            p.plane.w_max_deg,
            p.plane.w_step_deg,
            p.plane.poses,
            if p.plane.effector_pass {
                "; effector pass first (gripper open, no object): u_g, v_g, area_g of plane rows"
            } else {
                ""
            }
        ));
    }
    s.push_str(&dataset::header_line());
    s.push('\n');
    for sample in samples {
        s.push_str(&dataset::format_row(sample));
        s.push('\n');
    }
    s
}
