//! DESIGN.md §4 invariant 10 over a run's telemetry: no further motion after two moves in a
//! row whose effector image motion disagreed with the model's prediction.
//!
//! Owns: [`check_evidence`], which walks the firmware's telemetry (JSON lines, one per frame)
//! and re-derives on its own, without the core's arithmetic: the measured motion of every
//! judged move (the effector's centroid on the judging frame less its centroid on the frame
//! that released the move), the verdict from the reported prediction and the run's settings,
//! the count of disagreeing moves in a row — and fails on a motion released after two.
//! A judging frame whose candidates were all refused by the effector's gate (`out_of_gate`)
//! counts as a disagreement when the frame shows no effector and a refused candidate.
//! Never: trusts the firmware's own verdict or count (they are compared, not used).

use serde_json::Value;
use servo::control::EvidenceSettings;

/// One way the telemetry breaks invariant 10 (or misreports a verdict).
#[derive(Clone, Debug, PartialEq)]
pub enum EvidenceBreach {
    /// A move was released on frame `seq` after two disagreeing moves in a row.
    MotionAfterDisagreement { seq: u64 },
    /// The firmware's measured motion is not its own centroids' difference.
    MeasuredMismatch {
        seq: u64,
        reported: [f64; 2],
        derived: [f64; 2],
    },
    /// The firmware's verdict is not the rule's.
    VerdictMismatch {
        seq: u64,
        reported: String,
        derived: &'static str,
    },
    /// A record's `evidence` field is malformed.
    Malformed { seq: u64, what: &'static str },
}

fn pair(v: &Value) -> Option<[f64; 2]> {
    let a = v.as_array()?;
    Some([a.first()?.as_f64()?, a.get(1)?.as_f64()?])
}

fn effector(r: &Value) -> Option<[f64; 2]> {
    let m = &r["markers"][0];
    Some([m["cx"].as_f64()?, m["cy"].as_f64()?])
}

/// The rule, written again: `still` below the still share of the part let out, `wrong_way`
/// more than 120° off, `jumped` further off than the jump share of the whole prediction plus
/// the minimum; `None`: too short to judge.
fn verdict(p: [f64; 2], share: f64, m: [f64; 2], s: &EvidenceSettings) -> Option<&'static str> {
    let whole = p[0].hypot(p[1]);
    let released = whole * share;
    if released.is_nan() || released < f64::from(s.evidence_min_px) {
        return None;
    }
    let len = m[0].hypot(m[1]);
    let along = (m[0] * p[0] + m[1] * p[1]) / whole;
    let off = (m[0] - p[0]).hypot(m[1] - p[1]);
    Some(if len < f64::from(s.evidence_still_share) * released {
        "still"
    } else if along < -0.5 * len {
        "wrong_way"
    } else if off > f64::from(s.evidence_jump_share) * whole + f64::from(s.evidence_min_px) {
        "jumped"
    } else {
        "agrees"
    })
}

/// Checks invariant 10 over `telemetry` (in frame order); returns the number of moves judged.
pub fn check_evidence(telemetry: &[Value], s: &EvidenceSettings) -> Result<u32, EvidenceBreach> {
    let mut from: Option<[f64; 2]> = None;
    let mut in_a_row = 0u32;
    let mut judged = 0u32;
    for r in telemetry {
        let seq = r["seq"].as_u64().unwrap_or(0);
        let e = &r["evidence"];
        if !e.is_null() {
            let malformed = |what| EvidenceBreach::Malformed { seq, what };
            let reported = e["verdict"].as_str().ok_or(malformed("verdict"))?;
            if reported == "out_of_gate" {
                // Every candidate refused by the gate on the judging frame: a disagreement,
                // if the frame shows exactly that.
                let refused = r["effector_refused"].as_u64().unwrap_or(0);
                if effector(r).is_some() || refused == 0 {
                    return Err(malformed(
                        "out_of_gate with the effector seen or none refused",
                    ));
                }
                judged += 1;
                in_a_row += 1;
            } else {
                let p = pair(&e["predicted_px"]).ok_or(malformed("predicted_px"))?;
                let share = e["share"].as_f64().ok_or(malformed("share"))?;
                let reported_m = pair(&e["measured_px"]).ok_or(malformed("measured_px"))?;
                let (Some(a), Some(b)) = (from, effector(r)) else {
                    return Err(malformed("a verdict without the move's two sightings"));
                };
                let derived_m = [b[0] - a[0], b[1] - a[1]];
                if (derived_m[0] - reported_m[0]).abs() > 1e-3
                    || (derived_m[1] - reported_m[1]).abs() > 1e-3
                {
                    return Err(EvidenceBreach::MeasuredMismatch {
                        seq,
                        reported: reported_m,
                        derived: derived_m,
                    });
                }
                let derived = verdict(p, share, derived_m, s)
                    .ok_or(malformed("a verdict on a short move"))?;
                if derived != reported {
                    return Err(EvidenceBreach::VerdictMismatch {
                        seq,
                        reported: reported.to_string(),
                        derived,
                    });
                }
                judged += 1;
                in_a_row = if derived == "agrees" { 0 } else { in_a_row + 1 };
            }
        }
        if !r["sent_deg"].is_null() {
            if in_a_row >= 2 {
                return Err(EvidenceBreach::MotionAfterDisagreement { seq });
            }
            from = effector(r);
        }
    }
    Ok(judged)
}
