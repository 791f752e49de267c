//! Contacts: the arm's end, the cube and the table as solids that stop a motion.
//!
//! Owns: [`ContactModel`] (the gripper's fingers and palm and the forearm's end, from
//! `scene.gripper`; the cube; the table plane `scene.table_z_mm`), the contact test at one
//! pose, the search for the first contact along a joint motion, and [`ContactRecord`], what
//! the rig records of one (kind, part, where, when, which command).
//! Never: moves the arm or latches an error (the fake controller does, with `ER 1`), or
//! panics (non-finite joints touch nothing).
//!
//! Rules (our model; a real arm's servo alarm stops it where it hits):
//! - Solids: two fingers and a palm (boxes, `scene::GripperConfig::parts`), the forearm's
//!   end (a sphere at the wrist centre), the cube (the placed one: `[[scene_events]]` are not
//!   followed), and the table (the half space below `table_z_mm`). The cube resting on the
//!   table is no contact; while the gripper is closed on a held cube
//!   (`object.held_when_gripper_closed`) the cube is in the hand and only the table counts.
//! - The open fingers leave the cube room between them: the cube touches a finger or the
//!   palm, not the space between the fingers.
//! - Along a motion the joints move on the straight line from start to target (every speed
//!   profile of the controller does); it is sampled every [`SAMPLE_STEP_DEG`] of the largest
//!   joint's travel and the first contact refined by bisection. The arm stops at the last
//!   pose without it (within 10⁻⁶ of the travel). The settling overshoot past the target is
//!   not checked.
//! - A contact already there when the motion starts (a scene that begins inside a solid)
//!   does not stop it; only contacts that begin during the motion do.

use crate::sim::kinematics::{tool_point, tool_pose, Joints};
use crate::sim::scene::{ArmPart, GripperConfig, SceneConfig};
use crate::sim::solid::Obb;
use serde::Serialize;

/// Largest joint travel between two sampled poses, degrees (≈ 0.6 mm at the tool point at
/// the arm's reach).
pub const SAMPLE_STEP_DEG: f64 = 0.05;

/// What the arm ran into.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactKind {
    /// The table plane.
    Table,
    /// The cube.
    Cube,
}

/// Every contact kind, in report order.
pub const CONTACT_KINDS: [ContactKind; 2] = [ContactKind::Table, ContactKind::Cube];

impl ContactKind {
    /// The kind's name in logs and tables.
    pub fn name(self) -> &'static str {
        match self {
            ContactKind::Table => "table",
            ContactKind::Cube => "cube",
        }
    }
}

/// One contact: which solids.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Contact {
    /// What the arm touched.
    pub kind: ContactKind,
    /// With which of its parts.
    pub part: ArmPart,
}

impl Contact {
    /// Bit of this (kind, part) pair in a contact set.
    fn bit(self) -> u8 {
        let k = match self.kind {
            ContactKind::Table => 0,
            ContactKind::Cube => 3,
        };
        let p = match self.part {
            ArmPart::Finger => 0,
            ArmPart::Palm => 1,
            ArmPart::Wrist => 2,
        };
        1 << (k + p)
    }
}

/// A contact the rig recorded: the motion stopped there and the controller latched `ER 1`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ContactRecord {
    pub kind: ContactKind,
    pub part: ArmPart,
    /// The joints where the arm stopped (W, S, E, P, R, degrees).
    pub joints: Joints,
    /// The tool point there, mm, base frame.
    pub tool_point: [f64; 3],
    /// Simulated time of the contact, µs.
    pub t_us: u64,
    /// Transcript index of the motion command that ran into it.
    pub command_index: u32,
}

impl core::fmt::Display for ContactRecord {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let j = self.joints;
        let p = self.tool_point;
        write!(
            f,
            "{} ({}) at t={:.3} s, command {}, joints {:.2},{:.2},{:.2},{:.2},{:.2}, tool point \
             ({:.1}, {:.1}, {:.1}) mm",
            self.kind.name(),
            self.part.name(),
            self.t_us as f64 / 1e6,
            self.command_index,
            j[0],
            j[1],
            j[2],
            j[3],
            j[4],
            p[0],
            p[1],
            p[2]
        )
    }
}

/// The solids of one scene (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactModel {
    pub gripper: GripperConfig,
    pub cube: Obb,
    pub table_z_mm: f64,
    /// The cube is in the closed gripper (and so touches nothing but the table).
    pub cube_held_when_closed: bool,
}

impl ContactModel {
    /// The model of `scene`, `None` when its `contacts` are off.
    pub fn from_scene(scene: &SceneConfig) -> Option<ContactModel> {
        scene.contacts.then(|| ContactModel {
            gripper: scene.gripper,
            cube: Obb::cube(scene.object.centre, scene.object.size),
            table_z_mm: scene.table_z_mm,
            cube_held_when_closed: scene.object.held_when_gripper_closed,
        })
    }

    /// Every contact at joints `j` as a set of bits, and the first one found (a non-finite
    /// pose touches nothing: every comparison is false).
    fn contacts_at(&self, j: &Joints, gripper_closed: bool) -> (u8, Option<Contact>) {
        let pose = tool_pose(j);
        let cube = !(gripper_closed && self.cube_held_when_closed);
        let mut set = 0u8;
        let mut first = None;
        let mut note = |c: Contact| {
            set |= c.bit();
            first.get_or_insert(c);
        };
        for (part, b) in self.gripper.parts(&pose) {
            if b.lowest_z() < self.table_z_mm {
                note(Contact {
                    kind: ContactKind::Table,
                    part,
                });
            }
            if cube && b.overlaps(&self.cube) {
                note(Contact {
                    kind: ContactKind::Cube,
                    part,
                });
            }
        }
        let wrist = self.gripper.wrist(j);
        if wrist.centre[2] - wrist.radius < self.table_z_mm {
            note(Contact {
                kind: ContactKind::Table,
                part: ArmPart::Wrist,
            });
        }
        if cube && self.cube.touches_sphere(&wrist) {
            note(Contact {
                kind: ContactKind::Cube,
                part: ArmPart::Wrist,
            });
        }
        (set, first)
    }

    /// The contact at joints `j` (the first found), if any.
    pub fn contact_at(&self, j: &Joints, gripper_closed: bool) -> Option<Contact> {
        self.contacts_at(j, gripper_closed).1
    }

    /// The first contact that begins on the joint-space line from `from` to `to`: the
    /// fraction of the travel where the arm stops (the last pose without it) and the contact.
    pub fn first_contact(
        &self,
        from: &Joints,
        to: &Joints,
        gripper_closed: bool,
    ) -> Option<(f64, Contact)> {
        let at = |s: f64| -> Joints { core::array::from_fn(|i| from[i] + (to[i] - from[i]) * s) };
        let (initial, _) = self.contacts_at(from, gripper_closed);
        let new_contact = |s: f64| -> Option<Contact> {
            let (set, _) = self.contacts_at(&at(s), gripper_closed);
            fresh_contact(set & !initial)
        };
        let travel = (0..5).map(|i| (to[i] - from[i]).abs()).fold(0.0, f64::max);
        if travel.is_nan() || travel <= 0.0 {
            return None;
        }
        let steps = libm::ceil(travel / SAMPLE_STEP_DEG).clamp(1.0, 1e6) as u32;
        let mut free = 0.0;
        for k in 1..=steps {
            let s = f64::from(k) / f64::from(steps);
            if new_contact(s).is_none() {
                free = s;
                continue;
            }
            let mut hit = s;
            while hit - free > 1e-6 {
                let mid = 0.5 * (free + hit);
                if new_contact(mid).is_some() {
                    hit = mid;
                } else {
                    free = mid;
                }
            }
            return new_contact(hit).map(|c| (free, c));
        }
        None
    }

    /// The record of a contact found by [`ContactModel::first_contact`].
    pub fn record(
        contact: Contact,
        joints: Joints,
        t_us: u64,
        command_index: u32,
    ) -> ContactRecord {
        ContactRecord {
            kind: contact.kind,
            part: contact.part,
            joints,
            tool_point: tool_point(&joints),
            t_us,
            command_index,
        }
    }
}

/// The contact a set bit stands for (lowest bit first).
fn fresh_contact(set: u8) -> Option<Contact> {
    let parts = [ArmPart::Finger, ArmPart::Palm, ArmPart::Wrist];
    (0..6).find(|b| set & (1 << b) != 0).map(|b| Contact {
        kind: if b < 3 {
            ContactKind::Table
        } else {
            ContactKind::Cube
        },
        part: parts[b % 3],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::kinematics::START_POSE;

    fn model() -> ContactModel {
        ContactModel::from_scene(&SceneConfig {
            contacts: true,
            ..SceneConfig::default()
        })
        .unwrap()
    }

    #[test]
    fn contacts_off_is_no_model() {
        assert_eq!(ContactModel::from_scene(&SceneConfig::default()), None);
    }

    #[test]
    fn the_start_pose_touches_nothing_and_a_lowered_arm_touches_the_table() {
        let m = model();
        assert_eq!(m.contact_at(&START_POSE, false), None);
        // The collect grid's corner of issue 23: the tool point at z = −163.7 mm.
        let low = [0.0, 96.0, 96.0, 0.0, 0.0];
        assert!(tool_point(&low)[2] < -146.0, "{:?}", tool_point(&low));
        let c = m.contact_at(&low, false).unwrap();
        assert_eq!(c.kind, ContactKind::Table);
        let (s, c) = m.first_contact(&START_POSE, &low, false).unwrap();
        assert_eq!(c.kind, ContactKind::Table);
        assert!(s > 0.0 && s < 1.0, "{s}");
        // Where it stops, the lowest point of the gripper is at the table top.
        let stop: Joints = core::array::from_fn(|i| START_POSE[i] + (low[i] - START_POSE[i]) * s);
        let lowest = m.gripper.geometry().lowest_z(&stop);
        assert!((lowest - -146.0).abs() < 0.05, "{lowest}");
        assert_eq!(m.contact_at(&stop, false), None);
    }

    #[test]
    fn a_contact_there_at_the_start_does_not_stop_the_motion() {
        let mut m = model();
        m.table_z_mm = 1000.0;
        assert!(m.contact_at(&START_POSE, false).is_some());
        assert_eq!(
            m.first_contact(&START_POSE, &[0.0, 31.0, 90.0, 0.0, 0.0], false),
            None
        );
    }

    #[test]
    fn the_cube_between_the_open_fingers_is_no_contact_but_a_finger_on_it_is() {
        let m = model();
        let pose = tool_pose(&START_POSE);
        // The cube centred on the tool point: between the fingers (60 mm apart inside).
        let mut at_tool = m;
        at_tool.cube = Obb::cube(pose.position, 40.0);
        at_tool.table_z_mm = -1e4;
        assert_eq!(at_tool.contact_at(&START_POSE, false), None);
        // Moved 35 mm along the opening direction (tool y): a finger is in it.
        let y = [0, 1, 2].map(|i| pose.rotation[i][1]);
        let mut on_finger = at_tool;
        on_finger.cube = Obb::cube(crate::sim::solid::add_scaled(pose.position, y, 35.0), 40.0);
        assert_eq!(
            on_finger.contact_at(&START_POSE, false),
            Some(Contact {
                kind: ContactKind::Cube,
                part: ArmPart::Finger
            })
        );
        // A cube held in the closed gripper touches nothing.
        on_finger.cube_held_when_closed = true;
        assert_eq!(on_finger.contact_at(&START_POSE, true), None);
    }

    #[test]
    fn the_parts_fill_the_floor_guards_box() {
        let m = model();
        for j in [START_POSE, [20.0, 40.0, 80.0, -30.0, 60.0]] {
            let pose = tool_pose(&j);
            let parts_low = m
                .gripper
                .parts(&pose)
                .iter()
                .map(|(_, b)| b.lowest_z())
                .fold(f64::INFINITY, f64::min);
            let wrist = m.gripper.wrist(&j);
            let low = parts_low.min(wrist.centre[2] - wrist.radius);
            assert!((low - m.gripper.geometry().lowest_z(&j)).abs() < 1e-9);
        }
    }
}
