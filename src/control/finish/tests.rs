use super::*;

/// A linear arm near the goal: the image motion per degree of joints 1–4 (px) and ℓ's
/// response (c per px of in-plane motion, q per degree of joint 1).
struct Plant {
    j: [[f32; 4]; 2],
    c: [f32; 2],
    q: f32,
}

const PLANT: Plant = Plant {
    j: [[1.5, -4.0, -3.5, 0.8], [0.5, -5.0, -1.5, 0.3]],
    c: [0.002, -0.001],
    q: 0.03,
};

impl Plant {
    fn image(&self, d: &[f32; 4]) -> [f32; 2] {
        let row = |r: usize| (0..4).map(|k| self.j[r][k] * d[k]).sum::<f32>();
        [row(0), row(1)]
    }

    fn ell(&self, d: &[f32; 4]) -> f32 {
        let g = self.image(d);
        let in_plane = [g[0] - self.j[0][0] * d[0], g[1] - self.j[1][0] * d[0]];
        self.c[0] * in_plane[0] + self.c[1] * in_plane[1] + self.q * d[0]
    }
}

/// Moves `moves` (joints 1–4, degrees) on the plant, each measured.
fn learned(moves: &[[f32; 4]]) -> LocalJacobian {
    let mut f = LocalJacobian::default();
    let (mut g, mut l) = ([300.0f32, 200.0], 5.5f32);
    for d in moves {
        f.sent(g, Some(l), &[d[0], d[1], d[2], d[3], 0.0]);
        let m = PLANT.image(d);
        g = [g[0] + m[0], g[1] + m[1]];
        l += PLANT.ell(d);
        f.observe(g, Some(l));
    }
    f
}

/// An approach's last moves: joints 2–3 in changing ratios, the wrist a little, one plane
/// step of joint 1 first.
const MOVES: [[f32; 4]; 5] = [
    [-2.4, 0.0, 0.0, 0.0],
    [0.0, 6.0, 2.0, 0.3],
    [0.0, 4.0, -3.0, 0.3],
    [0.0, 2.0, 1.5, 0.1],
    [1.0, 1.0, -1.0, 0.0],
];

#[test]
fn nothing_is_solved_before_anything_was_measured() {
    let f = LocalJacobian::default();
    assert_eq!(f.joints23([5.0, -3.0], 0.0), None);
    assert_eq!(f.joint1_for([5.0, -3.0], 0.02, [0.0, 0.0]), None);
    assert_eq!(f.joint1_image_rate(), None);
}

#[test]
fn a_pure_joint_one_move_measures_the_joint_one_response() {
    let f = learned(&MOVES[..1]);
    assert!(f.joint1_measured());
    let [cu, cv, q, _] = f.j[2];
    assert!((q - PLANT.q).abs() < 0.002, "{q}");
    // No in-plane motion in a pure joint-1 move: c is left at its prior.
    assert_eq!([cu, cv], [0.0, 0.0]);
    // Joints 2–3 not yet measured: no finish move from it.
    assert_eq!(f.joints23([5.0, -3.0], 0.0), None);
}

#[test]
fn the_approach_moves_measure_the_jacobian_and_the_finish_move_lands() {
    let f = learned(&MOVES);
    let rate = f.joint1_image_rate().unwrap();
    assert!(
        (rate[0] - 1.5).abs() < 0.3 && (rate[1] - 0.5).abs() < 0.3,
        "{rate:?}"
    );
    // A finish move of 12 px with a depth correction of 0.04 in ℓ.
    let wanted = [8.0f32, -9.0];
    let phi = f.joint1_for(wanted, 0.04, rate).unwrap();
    let t = f.joints23(wanted, phi).unwrap();
    let d = [phi, t[0], t[1], 0.0];
    let got = PLANT.image(&d);
    let miss = libm::hypotf(got[0] - wanted[0], got[1] - wanted[1]);
    assert!(miss < 0.1 * 12.0, "{got:?} for {wanted:?}");
    let dl = PLANT.ell(&d);
    assert!((dl - 0.04).abs() < 0.01, "{dl}");
}

#[test]
fn joints_that_move_the_image_alike_give_no_solution() {
    let mut f = learned(&MOVES);
    // Joint 3 made to act exactly like joint 2.
    f.j[0][2] = f.j[0][1];
    f.j[1][2] = f.j[1][1];
    assert_eq!(f.joints23([5.0, -3.0], 0.0), None);
    // Joint 1 that does not move the depth where the image holds: no joint-1 part.
    let mut f = learned(&MOVES);
    f.j[2] = [0.0, 0.0, 0.001, 0.0];
    assert_eq!(f.joint1_for([5.0, -3.0], 0.04, [0.0, 0.0]), None);
}

#[test]
fn bad_numbers_and_forgotten_moves_teach_nothing() {
    let before = learned(&MOVES);
    let mut f = before;
    f.sent([300.0, 200.0], Some(5.5), &[0.0, 1.0, 1.0, 0.0, 0.0]);
    f.observe([f32::NAN, 200.0], Some(5.6));
    assert_eq!(f, before);
    f.sent([300.0, 200.0], Some(5.5), &[0.0, 1.0, 1.0, 0.0, 0.0]);
    f.forget_pending();
    f.observe([310.0, 190.0], Some(5.6));
    assert_eq!(f, before);
    // A non-finite increment is never pending.
    f.sent(
        [300.0, 200.0],
        Some(5.5),
        &[0.0, f32::INFINITY, 1.0, 0.0, 0.0],
    );
    f.observe([310.0, 190.0], Some(5.6));
    assert_eq!(f, before);
    // A clipped disc (no ℓ) still measures the image, never ℓ.
    f.sent([300.0, 200.0], None, &[0.0, 1.0, 1.0, 0.0, 0.0]);
    f.observe([292.5, 193.5], Some(5.6));
    assert_eq!(f.j[2], before.j[2]);
    assert_ne!(f.j[0], before.j[0]);
}

#[test]
fn a_joint_that_barely_moves_keeps_what_was_measured_about_it() {
    let f = learned(&MOVES[..1]);
    let p0 = f.p_ell[2][2];
    // Twenty wrist-only moves: joint 1's depth response stays measured.
    let mut g = f;
    for _ in 0..20 {
        g.sent([300.0, 200.0], Some(5.5), &[0.0, 0.0, 0.0, 0.5, 0.0]);
        g.observe([300.4, 200.15], Some(5.5));
    }
    assert!(g.joint1_measured());
    assert!(g.p_ell[2][2] <= 1.01 * p0, "{} vs {p0}", g.p_ell[2][2]);
}
