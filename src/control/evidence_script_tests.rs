//! The motion-evidence rule (DESIGN.md §4 invariant 10) in the scripted frames of
//! `scripted_tests`: a picture that does not follow the moves, and the policy scripts use
//! where their frames are not meant to follow them.

use super::*;

/// A policy that makes no prediction of its moves' image motion: for scripts whose frames do
/// not follow the moves (the motion-evidence rule then judges none of the policy's moves).
pub(crate) struct Unpredicted<A>(pub(super) A);
impl<A: ApproachPolicy> ApproachPolicy for Unpredicted<A> {
    fn displacement_range(&self, zone: usize) -> [(f32, f32); 2] {
        self.0.displacement_range(zone)
    }
    fn increments(&mut self, ctx: &ApproachContext) -> [f32; 3] {
        self.0.increments(ctx)
    }
    fn expected_motion(&self, _ctx: &ApproachContext, _increments: &[f32; 3]) -> Option<[f32; 2]> {
        None
    }
}

/// DESIGN.md §4 invariant 10: a picture that does not follow the moves (the effector stays
/// at G0 while the plane step with the first approach move and the approach move each were
/// predicted to move it by (20, −10) px) is no evidence of the arm: after the second such move
/// nothing moves again, Fault `marker_implausible`.
#[test]
fn a_picture_that_does_not_follow_the_moves_faults_implausible() {
    let mut k = to_first_approach_move();
    let judged: Vec<_> = [k.tel()]
        .iter()
        .chain(core::iter::empty())
        .filter_map(|t| t.evidence)
        .collect();
    assert_eq!(
        judged.len(),
        1,
        "the plane step's move was judged on frame 10"
    );
    assert_eq!(judged[0].verdict, crate::control::evidence::Verdict::Still);
    k.frame(G0, OBJ, FIX, Some(0));
    k.frame(G0, OBJ, FIX, None);
    assert_eq!(
        k.frame(G0, OBJ, FIX, None),
        "",
        "a third move on a still picture"
    );
    let t = k.tel();
    assert_eq!(t.fault, Some(FaultReason::MarkerImplausible));
    assert_eq!(t.evidence.map(|j| j.in_a_row), Some(2));
    assert_eq!(
        FaultReason::MarkerImplausible.as_str(),
        "marker_implausible"
    );
    for _ in 0..5 {
        assert_eq!(k.frame(G1, OBJ, FIX, Some(0)), "", "nothing after Fault");
    }
    k.finish_checker();
}
