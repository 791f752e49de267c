//! The fake controller with the rig's solids on (`scene.contacts`): a motion into the table or
//! the cube stops there, `ER` answers 1 until `RS`, and the contact is recorded.

use super::*;
use crate::sim::contact::{ContactKind, ContactModel};
use crate::sim::controller::split_replies;
use crate::sim::kinematics::{tool_pose, START_POSE};
use crate::sim::scene::{ArmPart, SceneConfig};
use crate::sim::solid::add_scaled;
use std::vec;

fn ctl(scene: Option<SceneConfig>) -> FakeController {
    let mut c = match FakeController::new(ControllerConfig::default()) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    };
    c.set_contacts(scene.and_then(|s| ContactModel::from_scene(&s)));
    c
}

fn send(c: &mut FakeController, bytes: &[u8], t: u64) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    c.receive(bytes, t, 0, &mut out);
    split_replies(&out)
}

fn adv(c: &mut FakeController, t: u64) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    c.advance(t, &mut out);
    split_replies(&out)
}

/// The table raised to 300 mm: 20 mm under the gripper's lowest corner at the start pose.
fn raised_table() -> SceneConfig {
    SceneConfig {
        contacts: true,
        table_z_mm: 300.0,
        ..SceneConfig::default()
    }
}

#[test]
fn a_move_into_the_table_stops_there_and_er_answers_1_until_rs() {
    let mut c = ctl(Some(raised_table()));
    let full = c.config().speed_model.motion_time_us(10.0, 10);
    // The shoulder forward 10°: the hand goes down into the table on the way.
    assert!(send(&mut c, b"MJ 0,10,0,0,0\rER\r", 0).is_empty());
    let t = c.transcript();
    let Outcome::Moved { end_us } = t[0].outcome else {
        panic!("{t:?}")
    };
    assert!(end_us < full, "stopped early: {end_us} of {full} µs");
    assert!(c.contacts().is_empty(), "not before it happens");
    assert!(adv(&mut c, end_us - 1).is_empty());
    assert_eq!(adv(&mut c, end_us), vec![b"1".to_vec()]);
    let rec = c.contacts()[0];
    assert_eq!(c.contacts().len(), 1);
    assert_eq!(
        (rec.kind, rec.t_us, rec.command_index),
        (ContactKind::Table, end_us, 0)
    );
    let stop = c.joints_at(end_us + 1);
    assert_eq!(stop, rec.joints);
    assert!(stop[1] > 30.0 && stop[1] < 40.0, "{stop:?}");
    let lowest = c
        .contact_model
        .map(|m| m.gripper.geometry().lowest_z(&stop))
        .unwrap_or(f64::NAN);
    assert!(
        (lowest - 300.0).abs() < 0.05,
        "stopped at the table top: {lowest}"
    );
    // Latched: the next motion is refused, the arm stays.
    let t1 = end_us + 10_000;
    assert_eq!(send(&mut c, b"MJ 0,1,0,0,0\rER\r", t1), vec![b"1".to_vec()]);
    assert_eq!(c.joints_at(t1 + 100_000), stop);
    // RS clears it; a move away from the table runs to its end.
    assert_eq!(send(&mut c, b"RS\rER\r", t1 + 1), vec![b"0".to_vec()]);
    assert!(send(&mut c, b"MJ 0,-5,0,0,0\rER\r", t1 + 2).is_empty());
    let back = c.config().speed_model.motion_time_us(5.0, 10);
    assert_eq!(adv(&mut c, t1 + 2 + back), vec![b"0".to_vec()]);
    assert!((c.joints_at(t1 + 3 + back)[1] - (stop[1] - 5.0)).abs() < 1e-9);
    assert_eq!(c.contacts().len(), 1);
}

#[test]
fn without_contacts_the_same_move_runs_through_the_table() {
    let mut c = ctl(Some(SceneConfig {
        contacts: false,
        ..raised_table()
    }));
    assert!(send(&mut c, b"MJ 0,10,0,0,0\rER\r", 0).is_empty());
    let full = c.config().speed_model.motion_time_us(10.0, 10);
    assert_eq!(adv(&mut c, full), vec![b"0".to_vec()]);
    assert!(c.contacts().is_empty());
    assert_eq!(c.joints_at(full), [0.0, 40.0, 90.0, 0.0, 0.0]);
}

#[test]
fn a_finger_swept_into_the_cube_is_a_cube_contact() {
    // The cube where the +y finger will be after the waist turns 10° (at the start pose it
    // is 5 mm clear of the −y finger).
    let target = [10.0, 30.0, 90.0, 0.0, 0.0];
    let pose = tool_pose(&target);
    let y = [0, 1, 2].map(|i| pose.rotation[i][1]);
    let mut scene = SceneConfig {
        contacts: true,
        ..SceneConfig::default()
    };
    scene.object.centre = add_scaled(pose.position, y, 50.0);
    let mut c = ctl(Some(scene));
    assert!(send(&mut c, b"MJ 10,0,0,0,0\rER\r", 0).is_empty());
    assert_eq!(adv(&mut c, 10_000_000), vec![b"1".to_vec()]);
    let rec = c.contacts()[0];
    assert_eq!((rec.kind, rec.part), (ContactKind::Cube, ArmPart::Finger));
    assert!(rec.joints[0] > 0.0 && rec.joints[0] < 10.0, "{rec:?}");
    assert_eq!(c.joints_at(10_000_000), rec.joints);
    // The start pose is untouched by it: the waist back is free.
    assert_eq!(
        c.contact_model
            .and_then(|m| m.contact_at(&START_POSE, false)),
        None
    );
}
