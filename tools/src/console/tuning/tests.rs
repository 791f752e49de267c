use super::*;
use serde_json::json;

fn body(v: Value) -> Map<String, Value> {
    object(v.to_string().as_bytes()).unwrap()
}

fn good() -> Value {
    json!({"marker": "object", "hue": [90, 150], "saturation": [0.4, 1], "value": [0.1, 1],
           "min_area": 30, "roi": [0, 0, 320, 240]})
}

fn err_of(v: Value) -> InputError {
    marker_spec(&body(v), 640, 480).unwrap_err()
}

#[test]
fn a_good_body_is_the_marker_s_settings() {
    let (m, s) = marker_spec(&body(good()), 640, 480).unwrap();
    assert_eq!(m, Marker::Object);
    assert_eq!((s.hsv.h_min, s.hsv.h_max, s.hsv.s_min), (90.0, 150.0, 0.4));
    assert_eq!(s.min_area, 30);
    assert_eq!(
        s.roi,
        Some(Roi {
            x0: 0,
            y0: 0,
            x1: 320,
            y1: 240
        })
    );
    let mut v = good();
    v["roi"] = Value::Null;
    v["hue"] = json!([340, 20]);
    let (_, s) = marker_spec(&body(v), 640, 480).unwrap();
    assert_eq!((s.roi, s.hsv.h_min, s.hsv.h_max), (None, 340.0, 20.0));
}

#[test]
fn every_bad_value_names_its_field() {
    let cases: Vec<(Value, &str, &str)> = vec![
        (json!({"hue": [90, 361]}), "markers.object.hue", "0..=360"),
        (json!({"hue": [90]}), "markers.object.hue", "[min, max]"),
        (json!({"hue": "red"}), "markers.object.hue", "[min, max]"),
        (
            json!({"saturation": [0.5, 1.5]}),
            "markers.object.saturation",
            "0..=1",
        ),
        (
            json!({"saturation": [0.9, 0.5]}),
            "markers.object.saturation",
            "exceed",
        ),
        (json!({"value": [-0.1, 1]}), "markers.object.value", "0..=1"),
        (
            json!({"value": [0.5, "x"]}),
            "markers.object.value",
            "number",
        ),
        (
            json!({"min_area": 0}),
            "markers.object.min_area",
            "1..=307200",
        ),
        (
            json!({"min_area": 2.5}),
            "markers.object.min_area",
            "whole number",
        ),
        (
            json!({"roi": [0, 0, 641, 10]}),
            "markers.object.roi",
            "0..=640",
        ),
        (
            json!({"roi": [10, 0, 10, 10]}),
            "markers.object.roi",
            "less than",
        ),
        (
            json!({"roi": [1, 2, 3]}),
            "markers.object.roi",
            "[x0, y0, x1, y1]",
        ),
        (json!({"marker": "gripper"}), "marker", "not a marker"),
        (json!({"colour": 1}), "colour", "unknown field"),
    ];
    for (patch, field, words) in cases {
        let mut v = good();
        for (k, x) in patch.as_object().unwrap() {
            v[k] = x.clone();
        }
        let e = err_of(v);
        assert_eq!(e.field, field, "{e}");
        assert!(e.problem.contains(words), "{e} (wanted {words:?})");
    }
    let mut v = good();
    v.as_object_mut().unwrap().remove("min_area");
    assert_eq!(err_of(v).field, "markers.object.min_area");
    assert_eq!(object(b"{\"a\":").unwrap_err().field, "body");
    assert_eq!(object(b"[1, 2]").unwrap_err().field, "body");
}

#[test]
fn the_tuner_refuses_what_the_firmware_refuses_and_counts_changes() {
    let mut t = Tuner::new(PerceptionSettings::default()).unwrap();
    assert_eq!(t.generation(), 1);
    let (m, spec) = marker_spec(&body(good()), 640, 480).unwrap();
    t.apply(m, spec).unwrap();
    assert_eq!(t.generation(), 2);
    t.apply(m, spec).unwrap();
    assert_eq!(t.generation(), 2, "the same settings again change nothing");
    // The fixed mark with the effector's range and no ROIs: both would pick one blob.
    let mut same = *t.settings().marker(Marker::Effector);
    same.roi = None;
    let e = t.apply(Marker::Fixed, same).unwrap_err();
    assert_eq!(e.field, "markers.fixed.roi", "{e}");
    assert_eq!(t.generation(), 2);
    assert_eq!(t.settings().marker(Marker::Object).min_area, 30);
}

#[test]
fn clicks_must_be_inside_the_frame() {
    let c = click(
        &body(json!({"marker": "effector", "x": 10.7, "y": 479})),
        640,
        480,
    );
    assert_eq!(c.unwrap(), (Marker::Effector, 10, 479));
    for (v, field) in [
        (json!({"marker": "effector", "x": 640, "y": 1}), "x"),
        (json!({"marker": "effector", "x": 1, "y": -1}), "y"),
        (json!({"marker": "effector", "x": 1}), "y"),
        (json!({"marker": "effector", "x": 1, "y": 1, "z": 0}), "z"),
    ] {
        assert_eq!(click(&body(v), 640, 480).unwrap_err().field, field);
    }
}
