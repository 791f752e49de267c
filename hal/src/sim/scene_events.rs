//! Scene events: the cube moved while the rig runs, so that track mode is rehearsed.
//!
//! Owns: [`SceneEvent`] (one `[[scene_events]]` table of the rig config: a jump — the cube is
//! at `cube` from frame `frame` on — or a slide — from `from_frame` to `to_frame` it moves at
//! constant speed from where it is to `to`), their validation (errors name
//! `scene_events[k].key`), and [`cube_centre_at`], the cube's centre on a frame: a pure
//! function of the frame's sequence number, so lockstep runs stay byte-identical.
//! Never: renders (the renderer asks where the cube is), reads a clock, or allocates per frame.
//!
//! ```toml
//! [[scene_events]]
//! frame = 400                      # jump
//! cube = [330.0, -120.0, -126.0]
//! [[scene_events]]
//! from_frame = 900                 # slide, ends at to_frame
//! to_frame = 1020
//! to = [420.0, 0.0, -126.0]
//! ```
//! Events come in frame order and do not overlap: each starts after the previous one ended.

use serde::{Deserialize, Serialize};
#[cfg(test)]
use std::vec;
use std::{format, string::String};

/// One scene event (see the module doc): either `frame` + `cube`, or `from_frame` +
/// `to_frame` + `to`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneEvent {
    /// Jump: the first frame (sequence number) with the cube at `cube`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<u32>,
    /// Jump: the cube's new centre (mm, base frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cube: Option<[f64; 3]>,
    /// Slide: the last frame the cube is where the previous events left it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from_frame: Option<u32>,
    /// Slide: the first frame the cube is at `to`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to_frame: Option<u32>,
    /// Slide: where it ends (mm, base frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<[f64; 3]>,
}

/// What a valid event does.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Jump {
        frame: u32,
        cube: [f64; 3],
    },
    Slide {
        from: u32,
        to_frame: u32,
        to: [f64; 3],
    },
}

impl SceneEvent {
    fn kind(&self) -> Option<Kind> {
        match (
            self.frame,
            self.cube,
            self.from_frame,
            self.to_frame,
            self.to,
        ) {
            (Some(frame), Some(cube), None, None, None) => Some(Kind::Jump { frame, cube }),
            (None, None, Some(from), Some(to_frame), Some(to)) => {
                Some(Kind::Slide { from, to_frame, to })
            }
            _ => None,
        }
    }

    /// (first frame it changes anything, last frame it changes anything).
    fn span(&self) -> Option<(u32, u32)> {
        match self.kind()? {
            Kind::Jump { frame, .. } => Some((frame, frame)),
            Kind::Slide { from, to_frame, .. } => Some((from, to_frame)),
        }
    }
}

/// A wrong event: the key relative to the rig config (`scene_events[1].to_frame`) and why.
#[derive(Clone, Debug, PartialEq)]
pub struct EventError {
    pub key: String,
    pub problem: String,
}

/// Checks every event and their order.
pub fn validate(events: &[SceneEvent]) -> Result<(), EventError> {
    let mut previous_end: Option<u32> = None;
    for (k, e) in events.iter().enumerate() {
        let key = |field: &str| {
            if field.is_empty() {
                format!("scene_events[{k}]")
            } else {
                format!("scene_events[{k}].{field}")
            }
        };
        let kind = e.kind().ok_or_else(|| EventError {
            key: key(""),
            problem: "must be a jump (frame, cube) or a slide (from_frame, to_frame, to), \
                      with exactly those keys"
                .into(),
        })?;
        let (field, p) = match kind {
            Kind::Jump { cube, .. } => ("cube", cube),
            Kind::Slide { to, .. } => ("to", to),
        };
        if !p.iter().all(|x| x.is_finite()) {
            return Err(EventError {
                key: key(field),
                problem: format!("must be finite (mm), got {p:?}"),
            });
        }
        if let Kind::Slide { from, to_frame, .. } = kind {
            if to_frame <= from {
                return Err(EventError {
                    key: key("to_frame"),
                    problem: format!("must be after from_frame ({from})"),
                });
            }
        }
        let (start, end) = e.span().unwrap_or((0, 0));
        if let Some(prev) = previous_end {
            if start <= prev {
                return Err(EventError {
                    key: key(if matches!(kind, Kind::Jump { .. }) {
                        "frame"
                    } else {
                        "from_frame"
                    }),
                    problem: format!(
                        "must be after the previous event's last frame ({prev}): events come in \
                         frame order and do not overlap"
                    ),
                });
            }
        }
        previous_end = Some(end);
    }
    Ok(())
}

/// The cube's centre on frame `frame`, starting from `placed` (the scene's `object.centre`).
/// Events that do not validate are ignored.
pub fn cube_centre_at(events: &[SceneEvent], placed: [f64; 3], frame: u32) -> [f64; 3] {
    let mut at = placed;
    for e in events {
        match e.kind() {
            Some(Kind::Jump { frame: f, cube }) => {
                if frame < f {
                    break;
                }
                at = cube;
            }
            Some(Kind::Slide { from, to_frame, to }) => {
                if frame >= to_frame {
                    at = to;
                    continue;
                }
                if frame > from && to_frame > from {
                    let s = f64::from(frame - from) / f64::from(to_frame - from);
                    at = core::array::from_fn(|i| at[i] + (to[i] - at[i]) * s);
                }
                break;
            }
            None => {}
        }
    }
    at
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jump(frame: u32, cube: [f64; 3]) -> SceneEvent {
        SceneEvent {
            frame: Some(frame),
            cube: Some(cube),
            ..SceneEvent::default()
        }
    }
    fn slide(from: u32, to_frame: u32, to: [f64; 3]) -> SceneEvent {
        SceneEvent {
            from_frame: Some(from),
            to_frame: Some(to_frame),
            to: Some(to),
            ..SceneEvent::default()
        }
    }

    #[test]
    fn jumps_and_slides_place_the_cube_by_frame() {
        let p = [390.0, 0.0, -126.0];
        let ev = [
            jump(10, [300.0, -100.0, -126.0]),
            slide(20, 30, [400.0, 0.0, -126.0]),
        ];
        assert_eq!(validate(&ev), Ok(()));
        assert_eq!(cube_centre_at(&ev, p, 9), p);
        assert_eq!(cube_centre_at(&ev, p, 10), [300.0, -100.0, -126.0]);
        assert_eq!(cube_centre_at(&ev, p, 20), [300.0, -100.0, -126.0]);
        assert_eq!(cube_centre_at(&ev, p, 25), [350.0, -50.0, -126.0]);
        assert_eq!(cube_centre_at(&ev, p, 30), [400.0, 0.0, -126.0]);
        assert_eq!(cube_centre_at(&ev, p, 9999), [400.0, 0.0, -126.0]);
        assert_eq!(cube_centre_at(&[], p, 50), p);
    }

    #[test]
    fn the_renderer_draws_the_cube_where_the_events_put_it() {
        use crate::sim::camera::Camera;
        use crate::sim::kinematics::START_POSE;
        use crate::sim::render::{Conditions, RenderSettings, Renderer};
        use crate::sim::scene::{Scene, SceneConfig};
        let moved = [330.0, -60.0, -126.0];
        let new = |cfg: SceneConfig| {
            Renderer::new(
                Scene::new(Camera::thesis(), cfg).unwrap(),
                RenderSettings::default(),
                7,
            )
            .unwrap()
        };
        let mut with_events = new(SceneConfig::default()).with_scene_events(&[jump(10, moved)]);
        let mut there = SceneConfig::default();
        there.object.centre = moved;
        let mut placed_there = new(there);
        let frame = |r: &mut Renderer, n: u32| {
            let mut out = vec![0u8; r.frame_len()];
            r.render(&START_POSE, n, &Conditions::default(), &mut out)
                .unwrap();
            out
        };
        let (a9, b9) = (frame(&mut with_events, 9), frame(&mut placed_there, 9));
        let (a10, b10) = (frame(&mut with_events, 10), frame(&mut placed_there, 10));
        assert_ne!(
            a9, b9,
            "before the jump the cube is where the scene placed it"
        );
        assert_eq!(
            a10, b10,
            "from the jump on it is at the event's place, byte for byte"
        );
    }

    #[test]
    fn bad_events_name_their_key() {
        let key = |ev: &[SceneEvent]| validate(ev).unwrap_err().key;
        let mixed = SceneEvent {
            to: Some([0.0; 3]),
            ..jump(3, [0.0; 3])
        };
        assert_eq!(key(&[mixed]), "scene_events[0]");
        assert_eq!(key(&[SceneEvent::default()]), "scene_events[0]");
        assert_eq!(
            key(&[jump(3, [f64::NAN, 0.0, 0.0])]),
            "scene_events[0].cube"
        );
        assert_eq!(key(&[slide(5, 5, [0.0; 3])]), "scene_events[0].to_frame");
        assert_eq!(
            key(&[jump(9, [0.0; 3]), jump(9, [1.0; 3])]),
            "scene_events[1].frame"
        );
        assert_eq!(
            key(&[slide(5, 20, [0.0; 3]), slide(20, 30, [1.0; 3])]),
            "scene_events[1].from_frame"
        );
    }
}
