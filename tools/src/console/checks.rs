//! What a tuning must pass before the console calls it good: marker ranges that do not
//! overlap, and markers that are still seen.
//!
//! Owns: the overlap rule of two markers' HSV ranges (they share a colour: hue arcs, wrapping
//! through 0, saturation and value intervals all intersect; equal ranges are the shared class
//! the core allows with separate ROIs, not an overlap), the words of an overlap (which marker
//! keeps the shared colours: the class table gives a colour to the first marker, in the order
//! effector, object, fixed), and the words of a lost marker.
//! Never: changes a setting, or judges what the core's own validation judges (that runs
//! before these).

use servo::perception::{marker_name, HsvRange, Marker, PerceptionSettings, MARKERS};

/// The arcs of a hue range on 0..=360 (one, or two when it wraps through 0).
fn arcs(h: &HsvRange) -> Vec<(f32, f32)> {
    if h.h_min <= h.h_max {
        vec![(h.h_min, h.h_max)]
    } else {
        vec![(h.h_min, 360.0), (0.0, h.h_max)]
    }
}

fn meet(a: (f32, f32), b: (f32, f32)) -> bool {
    a.0 <= b.1 && b.0 <= a.1
}

/// True when some colour is in both ranges (equal ranges included).
pub fn share_colours(a: &HsvRange, b: &HsvRange) -> bool {
    let hue = arcs(a)
        .into_iter()
        .any(|x| arcs(b).into_iter().any(|y| meet(x, y)));
    hue && meet((a.s_min, a.s_max), (b.s_min, b.s_max))
        && meet((a.v_min, a.v_max), (b.v_min, b.v_max))
}

/// One sentence per pair of markers whose different ranges share colours.
pub fn overlaps(s: &PerceptionSettings) -> Vec<String> {
    let mut out = Vec::new();
    for a in MARKERS {
        for b in MARKERS {
            if (b as usize) <= (a as usize) {
                continue;
            }
            let (ra, rb) = (s.marker(a).hsv, s.marker(b).hsv);
            if ra != rb && share_colours(&ra, &rb) {
                out.push(overlap_sentence(a, &ra, b, &rb));
            }
        }
    }
    out
}

fn range_text(h: &HsvRange) -> String {
    format!(
        "hue {}–{}°, saturation {:.2}–{:.2}, value {:.2}–{:.2}",
        h.h_min, h.h_max, h.s_min, h.s_max, h.v_min, h.v_max
    )
}

/// `first` comes before `second` in the class table, so it keeps the shared colours.
fn overlap_sentence(first: Marker, a: &HsvRange, second: Marker, b: &HsvRange) -> String {
    let (f, s) = (marker_name(first), marker_name(second));
    format!(
        "markers.{s} ({}) shares colours with markers.{f} ({}): a pixel of both goes to the \
         {f}, so the {s} loses it; narrow one of them until they part",
        range_text(b),
        range_text(a)
    )
}

/// The sentence for markers not seen in the frame checked.
pub fn lost_sentence(lost: &[Marker]) -> Option<String> {
    if lost.is_empty() {
        return None;
    }
    let names: Vec<&str> = lost.iter().map(|&m| marker_name(m)).collect();
    Some(format!(
        "with these settings the current frame shows no {} (seen: no)",
        names.join(", no ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use servo::perception::{BLUE, GREEN, RED};

    #[test]
    fn the_default_markers_do_not_overlap() {
        assert!(overlaps(&PerceptionSettings::default()).is_empty());
        assert!(overlaps(&PerceptionSettings::thesis_red_red()).is_empty());
        assert!(!share_colours(&RED, &GREEN) && !share_colours(&GREEN, &BLUE));
    }

    #[test]
    fn a_red_object_range_overlaps_the_red_effector_through_0() {
        let mut s = PerceptionSettings::default();
        s.markers[Marker::Object as usize].hsv = HsvRange {
            h_min: 345.0,
            h_max: 15.0,
            ..RED
        };
        let o = overlaps(&s);
        assert_eq!(o.len(), 1, "{o:?}");
        assert!(
            o[0].starts_with("markers.object (hue 345–15°")
                && o[0].contains("goes to the effector"),
            "{o:?}"
        );
        // Apart in saturation: no colour is in both.
        let pale = HsvRange {
            s_min: 0.1,
            s_max: 0.4,
            ..RED
        };
        assert!(!share_colours(&RED, &pale));
        assert!(share_colours(
            &RED,
            &HsvRange {
                h_min: 20.0,
                h_max: 40.0,
                ..RED
            }
        ));
    }

    #[test]
    fn lost_markers_are_named() {
        assert_eq!(lost_sentence(&[]), None);
        assert_eq!(
            lost_sentence(&[Marker::Object, Marker::Fixed]).unwrap(),
            "with these settings the current frame shows no object, no fixed (seen: no)"
        );
    }
}
