//! The layup coverage planner over the C ABI (thesis §7.5.4–7.5.5): the strips a roller of a
//! given width must roll to cover a planar (possibly inclined) quadrilateral part.

use crate::boundary::guard;
use crate::errors::skill_error;
use crate::tsk_status;
use nalgebra::Vector3;
use teleskill_skills::cartesian::Pose;
use teleskill_skills::coverage;

fn write_pose(p: &Pose, out: &mut [f64]) {
    let q = p.orientation;
    out.copy_from_slice(&[p.position.x, p.position.y, p.position.z, q.w, q.i, q.j, q.k]);
}

/// Most strips a plan may have (TSK_ERR_SKILL_CONFIG beyond it, see tsk_coverage_plan).
pub const TSK_COVERAGE_MAX_STRIPS: usize = 100_000;
const _: () = assert!(TSK_COVERAGE_MAX_STRIPS == teleskill_skills::coverage::MAX_STRIPS);

/// Plans the strips over the part with corners `vertices` (12 doubles: P1, P2, P3, P4 as x, y, z
/// [m], in order around the part; they may deviate from their plane by `planarity_tolerance` [m]).
/// Strips run along P1→P2, stacked from edge P1P2 towards P4P3, ⌈part width / `roller_width`⌉ of
/// them, alternating direction; the tool z axis points into the part (along −normal), its x axis
/// along the rolling direction.
///
/// Outputs: `*n_strips` the number of strips n; `strips` (`strips_len` ≥ 14·n doubles) the strips
/// in execution order, each start pose then goal pose (x, y, z, qw, qx, qy, qz); `transitions`
/// (may be NULL; else `transitions_len` ≥ 21·(n − 1)) three waypoint poses per junction: lifted
/// by `clearance` [m] above the previous goal, above the next start, the next start; `normal` (3
/// doubles, may be NULL) the unit plane normal (z ≥ 0). Pass `strips` = NULL with `strips_len` = 0
/// to ask only for n (and the normal; the plan is not built). A buffer too short gives
/// TSK_ERR_SIZE_MISMATCH and nothing is written; collinear or non-planar corners give
/// TSK_ERR_SKILL_GEOMETRY, a non-positive roller width, or one so small that the part would need
/// more than TSK_COVERAGE_MAX_STRIPS strips, TSK_ERR_SKILL_CONFIG (the reason in
/// tsk_last_error_message). Slow path (allocates).
#[no_mangle]
pub unsafe extern "C" fn tsk_coverage_plan(
    vertices: *const f64,
    roller_width: f64,
    clearance: f64,
    planarity_tolerance: f64,
    strips: *mut f64,
    strips_len: usize,
    transitions: *mut f64,
    transitions_len: usize,
    normal: *mut f64,
    n_strips: *mut usize,
) -> tsk_status {
    guard(|| {
        require!(n_strips);
        ensure!(!strips.is_null() || strips_len == 0, TSK_ERR_NULL_POINTER);
        // The corners are copied before any output is written.
        let v: [f64; 12] = try_array!(vertices);
        ensure!(v.iter().chain(&[roller_width, clearance, planarity_tolerance]).all(|x| x.is_finite()), TSK_ERR_NON_FINITE);
        let corners = std::array::from_fn(|k| Vector3::new(v[3 * k], v[3 * k + 1], v[3 * k + 2]));
        let (n, plane_normal) = coverage::strip_count(&corners, roller_width, clearance, planarity_tolerance).map_err(skill_error)?;
        let query = strips.is_null();
        ensure!(query || (strips_len >= 14 * n && (transitions.is_null() || transitions_len >= 21 * (n - 1))), TSK_ERR_SIZE_MISMATCH);
        if !query {
            let plan = coverage::plan(&corners, roller_width, clearance, planarity_tolerance).map_err(skill_error)?;
            debug_assert_eq!(plan.strips.len(), n);
            let out = try_slice_mut!(strips, 14 * n);
            for (s, chunk) in plan.strips.iter().zip(out.chunks_exact_mut(14)) {
                write_pose(&s.start, &mut chunk[..7]);
                write_pose(&s.goal, &mut chunk[7..]);
            }
            if !transitions.is_null() {
                let out = try_slice_mut!(transitions, 21 * (n - 1));
                for (t, chunk) in plan.transitions.iter().zip(out.chunks_exact_mut(21)) {
                    for (w, pose) in t.waypoints.iter().zip(chunk.chunks_exact_mut(7)) {
                        write_pose(w, pose);
                    }
                }
            }
        }
        if let Some(normal) = opt_out!(normal as *mut [f64; 3]) {
            normal.write(plane_normal.into());
        }
        try_out!(n_strips).write(n);
        Ok(())
    })
}
