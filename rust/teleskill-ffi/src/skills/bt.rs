//! Behaviour trees over the C ABI (Colledanchise & Ögren 2018; skills as action nodes as in
//! Saveriano & Piater 2020, thesis §6.3.2 and its Algorithm 1): the tree is described by a flat
//! node array, built once, and ticked with the leaves answered by a C callback.

use crate::boundary::{fail_with, guard, Handle};
use crate::errors::fail;
use super::skill::raw_i32;
use crate::tsk_status;

impl_handle!(tsk_bt);
use std::ffi::c_void;
use teleskill_skills::bt::{BehaviorTree, Leaves, NodeId, NodeStatus, TreeBuilder};

/// Deepest tree accepted: ticking recurses once per level, so the depth is bounded to keep the
/// stack use of a tick small on any thread.
pub const TSK_BT_MAX_DEPTH: usize = 64;

/// Node kinds of a behaviour tree.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum tsk_bt_node_kind {
    /// Leaf: the callback answers TSK_BT_SUCCESS (holds) or TSK_BT_FAILURE.
    TSK_BT_CONDITION = 0,
    /// Leaf: the callback ticks the action once and answers SUCCESS, FAILURE or RUNNING.
    TSK_BT_ACTION = 1,
    /// Ticks its children in order; fails on the first failure, succeeds when all succeed;
    /// resumes at the running child on the next tick.
    TSK_BT_SEQUENCE = 2,
    /// Ticks its children in order; succeeds on the first success, fails when all fail;
    /// resumes at the running child on the next tick.
    TSK_BT_FALLBACK = 3,
    /// Two children [condition, body]: `while !condition { body }` — succeeds when the condition
    /// holds, fails when the body fails, otherwise runs (and restarts) the body.
    TSK_BT_REPEAT_UNTIL = 4,
}

/// Result of a node or of a tick.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum tsk_bt_status {
    TSK_BT_SUCCESS = 0,
    TSK_BT_FAILURE = 1,
    TSK_BT_RUNNING = 2,
}

/// One node of a tree description. Leaves (condition, action) carry `leaf_id`, passed to the
/// callback, and no children; composites list their children as `n_children` node indices
/// starting at `children[first_child]` (in tick order).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_bt_node {
    /// A tsk_bt_node_kind value.
    pub kind: tsk_bt_node_kind,
    pub leaf_id: u16,
    pub first_child: usize,
    pub n_children: usize,
}

/// Answers one leaf: `kind` is TSK_BT_CONDITION or TSK_BT_ACTION, the return value a
/// tsk_bt_status (conditions: SUCCESS or FAILURE only). Any other value makes the tick fail with
/// TSK_ERR_BT_LEAF. The callback must not call back into the tree being ticked, and must return
/// normally: a C++ exception or a longjmp out of it is undefined behaviour (only a Rust panic
/// unwinding through this "C-unwind" pointer is contained; see tsk_bt_tick).
pub type tsk_bt_leaf_fn = Option<unsafe extern "C-unwind" fn(user: *mut c_void, leaf_id: u16, kind: tsk_bt_node_kind) -> i32>;

/// A behaviour tree (flat arena, root first). Thread safety: not thread-safe (one thread ticks
/// it; the leaf callback runs on that thread, inside tsk_bt_tick). tsk_bt_tick allocates nothing
/// (when every leaf answers correctly). Ownership: made by tsk_bt_new, released by tsk_bt_free.
pub struct tsk_bt {
    inner: BehaviorTree,
    n_nodes: usize,
}

/// The caller's node array, read field by field through raw pointers (the `kind` field may hold
/// any number; see `raw_i32`), and the child index array.
struct Description<'a> {
    nodes: *const tsk_bt_node,
    n_nodes: usize,
    children: &'a [usize],
}

impl Description<'_> {
    fn kind(&self, k: usize) -> i32 {
        // SAFETY: k < n_nodes, which the caller guarantees readable.
        unsafe { raw_i32(std::ptr::addr_of!((*self.nodes.add(k)).kind)) }
    }

    fn leaf_id(&self, k: usize) -> u16 {
        // SAFETY: k < n_nodes, which the caller guarantees readable.
        unsafe { std::ptr::addr_of!((*self.nodes.add(k)).leaf_id).read() }
    }

    /// (first_child, n_children) of node k.
    fn span(&self, k: usize) -> (usize, usize) {
        // SAFETY: k < n_nodes, which the caller guarantees readable.
        unsafe { (std::ptr::addr_of!((*self.nodes.add(k)).first_child).read(), std::ptr::addr_of!((*self.nodes.add(k)).n_children).read()) }
    }

    /// Children of node k (only after `validate`).
    fn child_slice(&self, k: usize) -> &[usize] {
        let (first, n) = self.span(k);
        if n == 0 {
            &[]
        } else {
            &self.children[first..first + n]
        }
    }

    /// Checks every node on its own: kind, child counts, child indices.
    fn validate(&self) -> Result<(), (tsk_status, String)> {
        let bad = |m: String| Err((tsk_status::TSK_ERR_INVALID_PARAMETER, m));
        for k in 0..self.n_nodes {
            let kind = self.kind(k);
            let (first_child, n_children) = self.span(k);
            let (min, max) = match kind {
                0 | 1 => (0, 0),
                2 | 3 => (1, usize::MAX),
                4 => (2, 2),
                _ => return bad(format!("node {k}: kind {kind} is not a tsk_bt_node_kind")),
            };
            if n_children < min || n_children > max {
                return Err((tsk_status::TSK_ERR_SKILL_CONFIG, format!("node {k}: {n_children} children, kind {kind} takes {min}…{max}")));
            }
            if n_children > 0 {
                match first_child.checked_add(n_children) {
                    Some(end) if end <= self.children.len() => {}
                    _ => return bad(format!("node {k}: children {first_child}+{n_children} beyond the {} child entries", self.children.len())),
                }
                if let Some(c) = self.child_slice(k).iter().find(|&&c| c >= self.n_nodes) {
                    return bad(format!("node {k}: child index {c} but {} nodes", self.n_nodes));
                }
            }
        }
        Ok(())
    }

    /// Post-order walk from `root` into a TreeBuilder (children before parents), rejecting
    /// cycles, shared children, unreachable nodes and trees deeper than TSK_BT_MAX_DEPTH.
    fn build(&self, root: usize) -> Result<BehaviorTree, (tsk_status, String)> {
        let cfg = |m: String| Err((tsk_status::TSK_ERR_SKILL_CONFIG, m));
        let n = self.n_nodes;
        let mut ids: Vec<Option<NodeId>> = vec![None; n];
        let mut open = vec![false; n];
        let mut stack: Vec<(usize, usize)> = vec![(root, 0)];
        open[root] = true;
        let mut b = TreeBuilder::new();
        let as_skill = |e: teleskill_skills::Error| (tsk_status::TSK_ERR_SKILL_CONFIG, e.to_string());
        while let Some(&(node, next)) = stack.last() {
            let kids = self.child_slice(node);
            if next < kids.len() {
                stack.last_mut().unwrap().1 += 1;
                let c = kids[next];
                if open[c] {
                    return cfg(format!("node {c} is its own ancestor (cycle through node {node})"));
                }
                if ids[c].is_some() {
                    return cfg(format!("node {c} has more than one parent"));
                }
                if stack.len() >= TSK_BT_MAX_DEPTH {
                    return cfg(format!("tree deeper than {TSK_BT_MAX_DEPTH} levels"));
                }
                open[c] = true;
                stack.push((c, 0));
                continue;
            }
            let child_ids: Vec<NodeId> = kids.iter().map(|&c| ids[c].expect("children are built first")).collect();
            let leaf = self.leaf_id(node);
            let id = match self.kind(node) {
                0 => b.condition(leaf),
                1 => b.action(leaf),
                2 => b.sequence(&child_ids),
                3 => b.fallback(&child_ids),
                _ => b.repeat_until(child_ids[0], child_ids[1]),
            }
            .map_err(as_skill)?;
            ids[node] = Some(id);
            open[node] = false;
            stack.pop();
        }
        if let Some(k) = ids.iter().position(|i| i.is_none()) {
            return cfg(format!("node {k} is not reachable from the root"));
        }
        b.build(ids[root].expect("root built")).map_err(as_skill)
    }
}

/// Builds a tree from `n_nodes` node descriptions (1 … 65534) and the `n_children` child indices
/// they refer to; `root` is the node ticked first. Every node must be reachable from the root
/// exactly once (no cycles, no shared subtrees), at most TSK_BT_MAX_DEPTH levels deep. An
/// undeclared kind or an index out of range gives TSK_ERR_INVALID_PARAMETER, a wrong child count,
/// cycle, shared or unreachable node TSK_ERR_SKILL_CONFIG (the node named in tsk_last_error_message).
#[no_mangle]
pub unsafe extern "C" fn tsk_bt_new(nodes: *const tsk_bt_node, n_nodes: usize, children: *const usize, n_children: usize, root: usize, out: *mut *mut tsk_bt) -> tsk_status {
    guard(|| {
        require!(nodes, out);
        ensure!(!children.is_null() || n_children == 0, TSK_ERR_NULL_POINTER);
        if n_nodes == 0 || n_nodes >= u16::MAX as usize {
            return fail_with(tsk_status::TSK_ERR_SIZE_MISMATCH, format!("a tree has 1 … {} nodes, got {n_nodes}", u16::MAX - 1));
        }
        if root >= n_nodes {
            return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("root {root} but {n_nodes} nodes"));
        }
        let children = try_slice!(children, n_children);
        let d = Description { nodes, n_nodes, children };
        let tree = d.validate().and_then(|()| d.build(root)).map_err(|(status, message)| fail(status, message))?;
        try_out!(out).write(tsk_bt { inner: tree, n_nodes }.into_raw());
        Ok(())
    })
}

/// Releases a tree. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_bt_free(tree: *mut tsk_bt) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_bt_new).
    unsafe { tsk_bt::free(tree) }
}

/// Number of nodes in the tree.
#[no_mangle]
pub unsafe extern "C" fn tsk_bt_node_count(tree: *const tsk_bt, count: *mut usize) -> tsk_status {
    guard(|| {
        require!(tree, count);
        try_out!(count).write(try_ref!(tree).n_nodes);
        Ok(())
    })
}

/// The callback as the tree's leaves. After the first bad answer no further leaf is asked (they
/// all read as failures) and the tick is reported as failed.
struct CallbackLeaves {
    f: unsafe extern "C-unwind" fn(*mut c_void, u16, tsk_bt_node_kind) -> i32,
    user: *mut c_void,
    bad: Option<(u16, tsk_bt_node_kind, i32)>,
}

impl Leaves for CallbackLeaves {
    fn condition(&mut self, id: u16) -> bool {
        if self.bad.is_some() {
            return false;
        }
        // SAFETY: the caller's callback with the caller's `user` pointer (tsk_bt_tick's contract).
        match unsafe { (self.f)(self.user, id, tsk_bt_node_kind::TSK_BT_CONDITION) } {
            0 => true,
            1 => false,
            other => {
                self.bad = Some((id, tsk_bt_node_kind::TSK_BT_CONDITION, other));
                false
            }
        }
    }

    fn action(&mut self, id: u16) -> NodeStatus {
        if self.bad.is_some() {
            return NodeStatus::Failure;
        }
        // SAFETY: the caller's callback with the caller's `user` pointer (tsk_bt_tick's contract).
        match unsafe { (self.f)(self.user, id, tsk_bt_node_kind::TSK_BT_ACTION) } {
            0 => NodeStatus::Success,
            1 => NodeStatus::Failure,
            2 => NodeStatus::Running,
            other => {
                self.bad = Some((id, tsk_bt_node_kind::TSK_BT_ACTION, other));
                NodeStatus::Failure
            }
        }
    }
}

/// Ticks the tree once from the root, asking `leaf(user, leaf_id, kind)` for every leaf reached;
/// `*result` receives the root's status. If the callback answers a value that is not a
/// tsk_bt_status for its leaf kind (RUNNING from a condition, any other number), or unwinds
/// (a Rust panic through the "C-unwind" callback), the tick stops asking leaves, the tree is reset
/// (tsk_bt_reset), `*result` is not written and TSK_ERR_BT_LEAF names the leaf in
/// tsk_last_error_message. Allocation-free when every leaf answers correctly.
///
/// The callback must return to the tick normally. Only a Rust panic is contained; a C++
/// exception thrown out of the callback, or a longjmp past this call, is undefined behaviour
/// (the tree's state and the panic boundary would be skipped): catch exceptions inside the
/// callback and answer a value that is not a tsk_bt_status instead, as the C++ wrapper's
/// BehaviorTree does.
#[no_mangle]
pub unsafe extern "C" fn tsk_bt_tick(tree: *mut tsk_bt, leaf: tsk_bt_leaf_fn, user: *mut c_void, result: *mut tsk_bt_status) -> tsk_status {
    guard(|| {
        let f = leaf.ok_or(tsk_status::TSK_ERR_NULL_POINTER)?;
        require!(tree, result);
        let tree = &mut try_mut!(tree).inner;
        let mut leaves = CallbackLeaves { f, user, bad: None };
        let ticked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| tree.tick(&mut leaves)));
        match (ticked, leaves.bad) {
            (Ok(s), None) => {
                let s = match s {
                    NodeStatus::Success => tsk_bt_status::TSK_BT_SUCCESS,
                    NodeStatus::Failure => tsk_bt_status::TSK_BT_FAILURE,
                    NodeStatus::Running => tsk_bt_status::TSK_BT_RUNNING,
                };
                try_out!(result).write(s);
                Ok(())
            }
            (Ok(_), Some((id, kind, value))) => {
                tree.reset();
                let what = if kind == tsk_bt_node_kind::TSK_BT_CONDITION { "condition" } else { "action" };
                fail_with(tsk_status::TSK_ERR_BT_LEAF, format!("{what} leaf {id} answered {value}, not a tsk_bt_status for its kind; the tree was reset"))
            }
            (Err(_), _) => {
                tree.reset();
                fail_with(tsk_status::TSK_ERR_BT_LEAF, "a leaf callback unwound (panicked) during the tick; the tree was reset")
            }
        }
    })
}

/// Clears every composite's memory: the next tick starts from the first children.
#[no_mangle]
pub unsafe extern "C" fn tsk_bt_reset(tree: *mut tsk_bt) -> tsk_status {
    guard(|| {
        try_mut!(tree).inner.reset();
        Ok(())
    })
}
