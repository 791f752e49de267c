//! A test double of [`Arm`]: an arm that sees through the rig's geometry (no pixels, no
//! link), for testing the protocol and the travel.
//!
//! Owns: the double only (compiled for tests alone).
//! Never: part of the tool; it asserts the step bound (a test double may panic).

use super::arm::{to_centideg, Arm, Observation};
use super::CollectError;
use servo::perception::Blob;
use servo_hal::sim::camera::Camera;
use servo_hal::sim::kinematics::{tool_point, START_POSE};
use servo_hal::sim::scene::{Scene, SceneConfig, SceneMarker};

/// An arm that sees through the rig's geometry (no pixels): for testing the protocol.
pub(super) struct GeometryArm {
    pub(super) joints_cd: [i32; 5],
    pub(super) closed: bool,
    scene: Scene,
    pub(super) moves: usize,
    /// MJ resolution (cd); every move must be on it.
    pub(super) resolution_cd: i32,
    floor: servo::control::floor::FloorGuard,
    /// False once a move was made that does not clear the floor.
    pub(super) all_moves_cleared: bool,
}

impl GeometryArm {
    pub(super) fn new() -> GeometryArm {
        GeometryArm {
            joints_cd: START_POSE.map(to_centideg),
            closed: false,
            scene: Scene::new(Camera::thesis(), SceneConfig::default()).unwrap(),
            moves: 0,
            resolution_cd: 1,
            floor: servo::control::floor::FloorGuard::new(&servo::control::FloorSettings::PROGRAM),
            all_moves_cleared: true,
        }
    }
    fn joints(&self) -> [f64; 5] {
        self.joints_cd.map(|c| f64::from(c) / 100.0)
    }
}

fn blob(e: Option<servo_hal::sim::scene::ExpectedBlob>) -> Option<Blob> {
    e.map(|b| Blob {
        area: b.area.round() as u32,
        cx: b.u as f32,
        cy: b.v as f32,
        ..Blob::default()
    })
}

impl Arm for GeometryArm {
    fn move_by(&mut self, centideg: [i32; 5]) -> Result<(), CollectError> {
        assert!(centideg
            .iter()
            .all(|c| c.abs() <= self.step_bound_centideg() && c % self.resolution_cd == 0));
        self.all_moves_cleared &= self.floor.clears(&self.joints_cd, &centideg);
        for (j, c) in self.joints_cd.iter_mut().zip(centideg) {
            *j += c;
        }
        self.moves += 1;
        Ok(())
    }
    fn grip(&mut self, closed: bool) -> Result<(), CollectError> {
        self.closed = closed;
        Ok(())
    }
    fn observe(&mut self) -> Result<Observation, CollectError> {
        let tp = tool_point(&self.joints());
        let mut scene = self.scene;
        if self.closed {
            scene.config.object.centre = tp;
        }
        Ok(Observation {
            effector: blob(scene.expected_blob(SceneMarker::Effector, tp)),
            object: blob(scene.expected_blob(SceneMarker::Object, tp)),
            fixed: blob(scene.expected_blob(SceneMarker::Fixed, tp)),
        })
    }
    fn joints_centideg(&self) -> [i32; 5] {
        self.joints_cd
    }
    fn step_bound_centideg(&self) -> i32 {
        1000
    }
    fn resolution_centideg(&self) -> i32 {
        self.resolution_cd
    }
    fn clears_floor(&self, from: [i32; 5], inc: [i32; 5]) -> bool {
        self.floor.clears(&from, &inc)
    }
    fn home_centideg(&self) -> [i32; 5] {
        START_POSE.map(to_centideg)
    }
}
