//! The finish stage's local model (issue 14): the image motion and the depth change of a
//! move, per degree of each joint, measured on the moves of this episode; near the goal the
//! move is solved from it instead of asked of the approach policy.
//!
//! Owns: [`LocalJacobian`], the 2×4 Jacobian J of the effector's centroid (u, v) (px) over
//! joints 1–4 at the arm's current pose, and the depth response of ℓ = ln(effector area)
//! (the depth error's variable), `Δℓ = c·Δg_p + q·Δθ1`: joints 2–4 move the tool point in
//! the arm's plane, so their depth change is a fixed linear function c of their image motion
//! Δg_p (the plane is oblique to the camera away from the middle zone; Δg_p is the image
//! motion less joint 1's, J's first column times Δθ1), and q is the depth change of one
//! degree of joint 1. From them, the move that gives a wanted
//! image motion and depth change ([`LocalJacobian::joint1_for`], then
//! [`LocalJacobian::joints23`]: joints 1–3, the wrist held).
//! Never: uses kinematics or the camera model, trusts an estimate it has not measured (a solved
//! move is used only when its predicted image motion is certain enough, the joint-1 column
//! only once measured), or solves a nearly singular system.
//!
//! How: every released move (plane step, approach move, undo, finish move) is measured on the
//! next decision frame: the increments as sent (re-parsed from the wire), the centroid's and
//! ℓ's change. Each row is estimated by recursive least squares with a prior of 0 (a Kalman
//! filter on the coefficients): older moves are forgotten by `FORGET` per move (the
//! Jacobian changes as the arm moves), and a move's weight falls with its size (a 10° move
//! is not linear). This is the uncalibrated servoing of Jägersand's and Hosoda's Broyden
//! estimators, with the noise weighed: ℓ's pixel noise (about 0.01, a 230 px² disc) is as
//! large as a small move's change, and a secant update would copy it into the estimate.
//!
//! Why a Jacobian in joint space and not a correction of the policy's displacement (which
//! this replaced): the nets' error on a move of a few px is itself a few px and changes from
//! pose to pose (0.5–0.8° mean error per joint, `servo-tools eval`'s nets table), so a
//! displacement asked of them cannot be made exact; the arm's own Jacobian near the goal is
//! smooth and is measured well by the approach's last moves.

/// Prior standard deviations of the image rows per joint (px per degree) and of the ℓ row
/// (per degree).
const PRIOR_IMG: [f32; 4] = [6.0, 8.0, 8.0, 4.0];
/// Prior standard deviations of the ℓ row's c (per px) and q (per degree); its fourth
/// regressor is always 0.
const PRIOR_ELL: [f32; 4] = [0.004, 0.004, 0.04, 0.04];
/// Measurement noise: the centroid's (px) and ℓ's, plus a share of the move's effect (the
/// arm is not linear over a long move).
const NOISE_PX: f32 = 0.3;
const NOISE_ELL: f32 = 0.012;
const NOISE_SHARE: f32 = 0.05;
/// The weight of what was measured about a joint before, at each move that turns it by
/// `FORGET_DEG` or more (less for a shorter turn: a joint that barely moved keeps what was
/// measured about it).
const FORGET: f32 = 0.75;
const FORGET_DEG: f32 = 2.0;
/// The same for the ℓ row's regressors (px, px, degrees): c is the arm plane's geometry and
/// holds over a long approach.
const FORGET_ELL: [f32; 4] = [100.0, 100.0, FORGET_DEG, 1.0];
/// A solved move is used when its predicted image motion is this certain: standard deviation
/// at most this share of the wanted motion, plus the centroid's noise.
const READY_SHARE: f32 = 0.25;
/// Joint 1's image response is measured when its variance is below this ((px/deg)²).
const READY_VAR: f32 = 0.25;
/// The ℓ response of joint 1 is measured when its variance is below this ((1/deg)²): one
/// 1° probe does it (about 40 % of a typical 0.03 per degree).
const JOINT1_VAR: f32 = 2e-4;
/// |q| below this (per degree): joint 1 barely moves the depth, no usable response.
const MIN_RATE: f32 = 0.002;
/// The rows of a solved system must be this far from dependent (|det| against the product
/// of the rows' norms).
const MIN_INDEPENDENCE: f32 = 0.05;

/// A move that is out: the effector's centroid and ℓ on its decision frame, and the
/// increments of joints 1–4 as sent (degrees).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Pending {
    g: [f32; 2],
    ell: Option<f32>,
    dtheta: [f32; 4],
}

/// The measured local Jacobian (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalJacobian {
    /// Rows u, v (px per degree) over joints 1–4, and the ℓ row: [c_u, c_v, q, 0].
    j: [[f32; 4]; 3],
    /// Covariance of the image rows (shared: the same regressor and noise) and of the ℓ row.
    p_img: [[f32; 4]; 4],
    p_ell: [[f32; 4]; 4],
    pending: Option<Pending>,
}

fn prior(sd: [f32; 4]) -> [[f32; 4]; 4] {
    let mut p = [[0.0; 4]; 4];
    for (i, s) in sd.iter().enumerate() {
        p[i][i] = s * s;
    }
    p
}

impl Default for LocalJacobian {
    fn default() -> Self {
        Self {
            j: [[0.0; 4]; 3],
            p_img: prior(PRIOR_IMG),
            p_ell: prior(PRIOR_ELL),
            pending: None,
        }
    }
}

/// One forgetting Kalman update of the rows `rows` (sharing covariance `p`, bounded by the
/// prior `sd`) with regressor `z`, measurements `y` and noise variance `noise`; regressor i
/// forgets fully from `forget[i]` on. Nothing changes when a number is not finite.
fn update<const R: usize>(
    rows: &mut [[f32; 4]; R],
    p: &mut [[f32; 4]; 4],
    sd: &[f32; 4],
    forget: &[f32; 4],
    z: &[f32; 4],
    y: &[f32; R],
    noise: f32,
) {
    let mut pp = *p;
    for (i, zi) in z.iter().enumerate() {
        let share = (libm::fabsf(*zi) / forget[i]).min(1.0);
        scale_row_and_column(&mut pp, i, libm::sqrtf(libm::powf(FORGET, -share)));
    }
    // Never less certain than the prior: a joint that has not moved stays at its prior.
    for (i, s) in sd.iter().enumerate() {
        let cap = s * s;
        if pp[i][i] > cap {
            let shrink = libm::sqrtf(cap / pp[i][i]);
            scale_row_and_column(&mut pp, i, shrink);
        }
    }
    let mut pz = [0.0f32; 4];
    for (i, row) in pp.iter().enumerate() {
        pz[i] = row.iter().zip(z).map(|(a, b)| a * b).sum();
    }
    let s = noise + pz.iter().zip(z).map(|(a, b)| a * b).sum::<f32>();
    if !(s.is_finite() && s > 0.0) {
        return;
    }
    let k = pz.map(|v| v / s);
    let mut next = *rows;
    for (row, &yr) in next.iter_mut().zip(y) {
        let predicted: f32 = row.iter().zip(z).map(|(a, b)| a * b).sum();
        let innovation = yr - predicted;
        for (c, &ki) in row.iter_mut().zip(&k) {
            *c += ki * innovation;
        }
    }
    for (i, row) in pp.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v -= k[i] * pz[j];
        }
    }
    if next
        .iter()
        .flatten()
        .chain(pp.iter().flatten())
        .all(|v| v.is_finite())
    {
        *rows = next;
        *p = pp;
    }
}

/// Scales coefficient i's variance by s² and its covariances by s (a covariance stays one).
fn scale_row_and_column(p: &mut [[f32; 4]; 4], i: usize, s: f32) {
    for row in p.iter_mut() {
        row[i] *= s;
    }
    for v in p[i].iter_mut() {
        *v *= s;
    }
}

fn norm(v: &[f32]) -> f32 {
    libm::sqrtf(v.iter().map(|x| x * x).sum())
}

impl LocalJacobian {
    /// A move went out from a frame with the effector at `g` and its ℓ (`None`: the disc
    /// was clipped by the border): `sent` = the increments as re-parsed from the wire.
    pub fn sent(&mut self, g: [f32; 2], ell: Option<f32>, sent: &[f32; 5]) {
        let dtheta = [sent[0], sent[1], sent[2], sent[3]];
        self.pending = dtheta
            .iter()
            .chain(g.iter())
            .all(|v| v.is_finite())
            .then_some(Pending { g, ell, dtheta });
    }

    /// Nothing to measure: cleared on every released move before its `sent` (so an undo,
    /// whose start the effector was missing on, teaches nothing) and on a replan.
    pub fn forget_pending(&mut self) {
        self.pending = None;
    }

    /// A decision frame after the move (the arm at rest): measure what it did.
    pub fn observe(&mut self, g: [f32; 2], ell: Option<f32>) {
        let Some(m) = self.pending.take() else {
            return;
        };
        let z = m.dtheta;
        let got = [g[0] - m.g[0], g[1] - m.g[1]];
        if !got.iter().all(|v| v.is_finite()) {
            return;
        }
        let share = NOISE_SHARE * norm(&got);
        let mut img = [self.j[0], self.j[1]];
        update(
            &mut img,
            &mut self.p_img,
            &PRIOR_IMG,
            &[FORGET_DEG; 4],
            &z,
            &got,
            NOISE_PX * NOISE_PX + share * share,
        );
        // The in-plane part of the image motion (joints 2–4's): the whole of it less joint 1's
        // (estimated before this move's update); none for a pure joint-1 move.
        let joint1_only = z[1] == 0.0 && z[2] == 0.0 && z[3] == 0.0;
        let in_plane = if joint1_only {
            [0.0, 0.0]
        } else {
            [got[0] - self.j[0][0] * z[0], got[1] - self.j[1][0] * z[0]]
        };
        self.j[0] = img[0];
        self.j[1] = img[1];
        if let (Some(before), Some(after)) = (m.ell, ell) {
            let dl = after - before;
            if dl.is_finite() {
                let share = NOISE_SHARE * libm::fabsf(dl);
                let mut rows = [self.j[2]];
                update(
                    &mut rows,
                    &mut self.p_ell,
                    &PRIOR_ELL,
                    &FORGET_ELL,
                    &[in_plane[0], in_plane[1], z[0], 0.0],
                    &[dl],
                    NOISE_ELL * NOISE_ELL + share * share,
                );
                self.j[2] = rows[0];
            }
        }
    }

    /// Joint 1's ℓ response is measured.
    pub fn joint1_measured(&self) -> bool {
        self.p_ell[2][2] <= JOINT1_VAR
    }

    /// The image motion of one degree of joint 1 (px), once measured.
    pub fn joint1_image_rate(&self) -> Option<[f32; 2]> {
        (self.p_img[0][0] <= READY_VAR).then(|| [self.j[0][0], self.j[1][0]])
    }

    /// The increments of joints 2 and 3 that move the image by `wanted` (px) while joint 1
    /// turns by `phi` degrees (the wrist held); `None` when the system is nearly singular, or
    /// the move's predicted image motion is not certain enough (`READY_SHARE`).
    pub fn joints23(&self, wanted: [f32; 2], phi: f32) -> Option<[f32; 2]> {
        let [a, b] = [self.j[0][1], self.j[0][2]];
        let [c, d] = [self.j[1][1], self.j[1][2]];
        let det = a * d - b * c;
        let scale = norm(&[a, b]) * norm(&[c, d]);
        if !(det.is_finite() && libm::fabsf(det) >= MIN_INDEPENDENCE * scale && scale > 0.0) {
            return None;
        }
        let w = [
            wanted[0] - self.j[0][0] * phi,
            wanted[1] - self.j[1][0] * phi,
        ];
        let out = [(d * w[0] - b * w[1]) / det, (a * w[1] - c * w[0]) / det];
        let z = [phi, out[0], out[1], 0.0];
        let mut var = 0.0f32;
        for (i, row) in self.p_img.iter().enumerate() {
            for (k, v) in row.iter().enumerate() {
                var += z[i] * v * z[k];
            }
        }
        let allowed = READY_SHARE * norm(&wanted) + NOISE_PX;
        let certain = var.is_finite() && var <= allowed * allowed;
        (certain && out.iter().all(|v| v.is_finite())).then_some(out)
    }

    /// The joint-1 part (degrees) of the move that moves the image by `wanted` (px) in all
    /// and ℓ by `wanted_l`, joint 1's image motion being `rate` per degree: the in-plane
    /// motion is then wanted − rate·φ, and ℓ moves by c·(wanted − rate·φ) + q·φ. `None`
    /// before joint 1 was measured, or when it barely moves the depth where the image holds
    /// (below 0.002 per degree).
    pub fn joint1_for(&self, wanted: [f32; 2], wanted_l: f32, rate: [f32; 2]) -> Option<f32> {
        if !self.joint1_measured() {
            return None;
        }
        let [cu, cv, q, _] = self.j[2];
        let response = q - (cu * rate[0] + cv * rate[1]);
        if !(response.is_finite() && libm::fabsf(response) >= MIN_RATE) {
            return None;
        }
        let phi = (wanted_l - (cu * wanted[0] + cv * wanted[1])) / response;
        phi.is_finite().then_some(phi)
    }
}

#[cfg(test)]
mod tests;
