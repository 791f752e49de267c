//! What changes from frame to frame in the camera image: the lighting, the hidden markers,
//! the white balance's cast and the decoys (issue 24: things of a marker's colour that are
//! not the marker, drawn over everything — a disc in image coordinates, or the whole frame).
//! Owns: [`Conditions`], [`ImageDecoy`] and a decoy's shape. Never: allocates.

use crate::sim::config::MAX_DECOYS;
use crate::sim::scene::{Polygon, Scene, SceneMarker, Shape, DISC_VERTICES};

/// What changes from frame to frame (driven by the fault schedule and the webcam's drift).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Conditions {
    /// Lighting factor multiplying the brightness (1 = normal), 0..=4.
    pub lighting: f64,
    /// Markers hidden on this frame, indexed by `SceneMarker as usize` (in addition to the
    /// settings' occlusion).
    pub hidden: [bool; 3],
    /// RGB gains of the white balance's cast (1, 1, 1 = none).
    pub white_balance: [f32; 3],
    /// Decoys of a marker's colour drawn over everything on this frame.
    pub decoys: [Option<ImageDecoy>; MAX_DECOYS],
}

impl Default for Conditions {
    fn default() -> Self {
        Conditions {
            lighting: 1.0,
            hidden: [false; 3],
            white_balance: [1.0; 3],
            decoys: [None; MAX_DECOYS],
        }
    }
}

/// One decoy on one frame: a disc in the image (px) of a marker's colour, or (radius ∞) the
/// whole frame in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageDecoy {
    pub colour_of: SceneMarker,
    pub centre_px: [f64; 2],
    pub radius_px: f64,
}

/// A decoy as a shape over everything: a disc in the image, or the whole frame.
pub(super) fn decoy_shape(scene: &Scene, d: &ImageDecoy) -> Option<Shape> {
    let c = &scene.config;
    let colour = match d.colour_of {
        SceneMarker::Effector => c.effector.colour,
        SceneMarker::Object => c.object.colour,
        SceneMarker::Fixed => c.fixed_mark.colour,
    };
    let mut outline = Polygon::new();
    if d.radius_px.is_infinite() {
        let (w, h) = (
            f64::from(scene.camera.width),
            f64::from(scene.camera.height),
        );
        for p in [
            [-1.0, -1.0],
            [w + 1.0, -1.0],
            [w + 1.0, h + 1.0],
            [-1.0, h + 1.0],
        ] {
            outline.push(p).ok()?;
        }
    } else {
        for k in 0..DISC_VERTICES {
            let a = core::f64::consts::TAU * (k as f64) / (DISC_VERTICES as f64);
            let (s, co) = libm::sincos(a);
            let p = [
                d.centre_px[0] + d.radius_px * co,
                d.centre_px[1] + d.radius_px * s,
            ];
            outline.push(p).ok()?;
        }
    }
    Some(Shape {
        marker: Some(d.colour_of),
        depth: f64::NEG_INFINITY,
        colour,
        outline,
        inv_depth: None,
    })
}
