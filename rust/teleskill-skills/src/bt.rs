//! A small behaviour tree (Colledanchise & Ögren 2018; skills as action nodes as in Saveriano &
//! Piater 2020, used by the thesis §6.3.2): sequence, fallback, condition and action nodes plus a
//! `RepeatUntil` loop, stored in a flat arena built once and ticked at control rate without
//! allocating. Sequences and fallbacks keep memory (they resume at the running child).
//!
//! [`algorithm1`] ships the thesis' Algorithm 1 (vision-driven rolling loop) as an example tree.

use crate::error::Error;

/// Result of ticking a node (stable numbers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum NodeStatus {
    /// Done, successfully.
    Success = 0,
    /// Done, failed.
    Failure = 1,
    /// Needs more ticks.
    Running = 2,
}

/// Node kinds; leaves carry a user id passed to [`Leaves`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeKind {
    /// Ticks children in order; fails on the first failure, succeeds when all succeed.
    Sequence,
    /// Ticks children in order; succeeds on the first success, fails when all fail.
    Fallback,
    /// Two children `[condition, body]`: succeeds when the condition holds, otherwise runs the body
    /// and, each time the body succeeds, starts it again (a `while !condition do body` loop).
    RepeatUntil,
    /// Leaf: asks [`Leaves::condition`].
    Condition(u16),
    /// Leaf: asks [`Leaves::action`].
    Action(u16),
}

/// What the tree's leaves do (implemented by the application).
pub trait Leaves {
    /// Evaluates condition `id`.
    fn condition(&mut self, id: u16) -> bool;
    /// Ticks action `id` once.
    fn action(&mut self, id: u16) -> NodeStatus;
}

#[derive(Debug, Clone, Copy)]
struct Node {
    kind: NodeKind,
    first: u16,
    count: u16,
}

/// A behaviour tree in a flat arena (node 0 is the root).
#[derive(Debug, Clone)]
pub struct BehaviorTree {
    nodes: Vec<Node>,
    children: Vec<u16>,
    memory: Vec<u16>,
}

/// Builds a tree bottom-up: add leaves and composites, then `build(root)`.
#[derive(Debug, Default)]
pub struct TreeBuilder {
    nodes: Vec<Node>,
    children: Vec<u16>,
}

/// Handle of a node while building.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NodeId(u16);

impl TreeBuilder {
    /// An empty builder.
    pub fn new() -> TreeBuilder {
        TreeBuilder::default()
    }

    fn push(&mut self, kind: NodeKind, children: &[NodeId]) -> Result<NodeId, Error> {
        if self.nodes.len() >= u16::MAX as usize {
            return Err(Error::InvalidConfig { field: "tree", reason: "too many nodes".into() });
        }
        let first = self.children.len() as u16;
        self.children.extend(children.iter().map(|c| c.0));
        self.nodes.push(Node { kind, first, count: children.len() as u16 });
        Ok(NodeId((self.nodes.len() - 1) as u16))
    }

    /// A condition leaf.
    pub fn condition(&mut self, id: u16) -> Result<NodeId, Error> {
        self.push(NodeKind::Condition(id), &[])
    }

    /// An action leaf.
    pub fn action(&mut self, id: u16) -> Result<NodeId, Error> {
        self.push(NodeKind::Action(id), &[])
    }

    /// A sequence over `children` (≥ 1).
    pub fn sequence(&mut self, children: &[NodeId]) -> Result<NodeId, Error> {
        if children.is_empty() {
            return Err(Error::InvalidConfig { field: "sequence", reason: "needs at least one child".into() });
        }
        self.push(NodeKind::Sequence, children)
    }

    /// A fallback over `children` (≥ 1).
    pub fn fallback(&mut self, children: &[NodeId]) -> Result<NodeId, Error> {
        if children.is_empty() {
            return Err(Error::InvalidConfig { field: "fallback", reason: "needs at least one child".into() });
        }
        self.push(NodeKind::Fallback, children)
    }

    /// `while !condition { body }`.
    pub fn repeat_until(&mut self, condition: NodeId, body: NodeId) -> Result<NodeId, Error> {
        self.push(NodeKind::RepeatUntil, &[condition, body])
    }

    /// Finishes the tree with `root` ticked first. Every node must be reachable exactly once.
    pub fn build(self, root: NodeId) -> Result<BehaviorTree, Error> {
        // Re-index so the root is node 0 (depth-first order), checking each node has one parent.
        let mut order = Vec::with_capacity(self.nodes.len());
        let mut seen = vec![false; self.nodes.len()];
        let mut stack = vec![root.0];
        while let Some(n) = stack.pop() {
            if seen[n as usize] {
                return Err(Error::InvalidConfig { field: "tree", reason: format!("node {n} has more than one parent") });
            }
            seen[n as usize] = true;
            order.push(n);
            let node = self.nodes[n as usize];
            for k in (0..node.count).rev() {
                stack.push(self.children[(node.first + k) as usize]);
            }
        }
        let mut new_index = vec![u16::MAX; self.nodes.len()];
        for (i, &n) in order.iter().enumerate() {
            new_index[n as usize] = i as u16;
        }
        let mut nodes = Vec::with_capacity(order.len());
        let mut children = Vec::with_capacity(self.children.len());
        for &n in &order {
            let node = self.nodes[n as usize];
            let first = children.len() as u16;
            for k in 0..node.count {
                children.push(new_index[self.children[(node.first + k) as usize] as usize]);
            }
            nodes.push(Node { kind: node.kind, first, count: node.count });
        }
        let memory = vec![0; nodes.len()];
        Ok(BehaviorTree { nodes, children, memory })
    }
}

impl BehaviorTree {
    /// Ticks the tree once from the root. Allocation-free.
    pub fn tick<L: Leaves>(&mut self, leaves: &mut L) -> NodeStatus {
        self.tick_node(0, leaves)
    }

    /// Clears every composite's memory (the next tick starts from the first children).
    pub fn reset(&mut self) {
        self.memory.iter_mut().for_each(|m| *m = 0);
    }

    fn reset_subtree(&mut self, n: u16) {
        let node = self.nodes[n as usize];
        self.memory[n as usize] = 0;
        for k in 0..node.count {
            let c = self.children[(node.first + k) as usize];
            self.reset_subtree(c);
        }
    }

    fn tick_node<L: Leaves>(&mut self, n: u16, leaves: &mut L) -> NodeStatus {
        let node = self.nodes[n as usize];
        match node.kind {
            NodeKind::Condition(id) => {
                if leaves.condition(id) {
                    NodeStatus::Success
                } else {
                    NodeStatus::Failure
                }
            }
            NodeKind::Action(id) => leaves.action(id),
            NodeKind::Sequence | NodeKind::Fallback => {
                let stop_on = if node.kind == NodeKind::Sequence { NodeStatus::Failure } else { NodeStatus::Success };
                let mut k = self.memory[n as usize];
                while k < node.count {
                    let c = self.children[(node.first + k) as usize];
                    match self.tick_node(c, leaves) {
                        NodeStatus::Running => {
                            self.memory[n as usize] = k;
                            return NodeStatus::Running;
                        }
                        s if s == stop_on => {
                            self.memory[n as usize] = 0;
                            return s;
                        }
                        _ => k += 1,
                    }
                }
                self.memory[n as usize] = 0;
                if node.kind == NodeKind::Sequence {
                    NodeStatus::Success
                } else {
                    NodeStatus::Failure
                }
            }
            NodeKind::RepeatUntil => {
                let cond = self.children[node.first as usize];
                let body = self.children[node.first as usize + 1];
                // Check the condition only between iterations (memory 0 = not inside the body).
                if self.memory[n as usize] == 0 {
                    if self.tick_node(cond, leaves) == NodeStatus::Success {
                        return NodeStatus::Success;
                    }
                    self.memory[n as usize] = 1;
                }
                match self.tick_node(body, leaves) {
                    NodeStatus::Running => NodeStatus::Running,
                    NodeStatus::Success => {
                        self.reset_subtree(body);
                        self.memory[n as usize] = 0;
                        NodeStatus::Running
                    }
                    NodeStatus::Failure => {
                        self.memory[n as usize] = 0;
                        NodeStatus::Failure
                    }
                }
            }
        }
    }
}

/// The thesis' Algorithm 1 (vision-based trajectory generation for rolling dough), as a tree:
///
/// ```text
/// RepeatUntil( Condition(SHAPE_REACHED),
///              Sequence\[ Action(APPROACH), Action(ROLL_FORWARD), Action(ROLL_BACK), Action(RETURN) \] )
/// ```
/// Each action runs a composite DMP (position and orientation primitives PS1…PS8 pairwise) from the
/// current pose to a goal computed from the vision feedback (start point P_st and rolling
/// direction) taken at the start of each pass. The dough is a simulated stand-in for the camera:
/// each pass stretches it along the rolling direction.
pub mod algorithm1 {
    use super::*;
    use crate::cartesian::{CartesianDmp, CartesianInput, CartesianModel, CartesianOutput, DmpConfig, Pose, Status};
    use crate::quat;
    use nalgebra::Vector3;

    /// Condition id: desired shape reached.
    pub const SHAPE_REACHED: u16 = 0;
    /// Action ids in pass order.
    pub const APPROACH: u16 = 0;
    /// Roll from P_st along the direction.
    pub const ROLL_FORWARD: u16 = 1;
    /// Roll back to P_st.
    pub const ROLL_BACK: u16 = 2;
    /// Return to the home pose.
    pub const RETURN: u16 = 3;

    /// The example tree.
    pub fn tree() -> Result<BehaviorTree, Error> {
        let mut b = TreeBuilder::new();
        let cond = b.condition(SHAPE_REACHED)?;
        let a = [b.action(APPROACH)?, b.action(ROLL_FORWARD)?, b.action(ROLL_BACK)?, b.action(RETURN)?];
        let pass = b.sequence(&a)?;
        let root = b.repeat_until(cond, pass)?;
        b.build(root)
    }

    /// Simulated vision: an elliptic dough whose semi-axes grow by `stretch` (fraction of the
    /// remaining error) along the axis rolled.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Dough {
        /// Centre \[m\] (base frame, on the table).
        pub centre: Vector3<f64>,
        /// Semi-axes along base x and y \[m\].
        pub semi_axes: [f64; 2],
        /// Desired radius \[m\].
        pub desired_radius: f64,
        /// Fraction of the remaining error removed per pass along an axis.
        pub stretch: f64,
        /// Tolerance on the radius \[m\].
        pub tolerance: f64,
    }

    impl Dough {
        /// Vision feedback: start point P_st (the centre, at rolling height) and the rolling
        /// direction (angle about z \[rad\]) along the axis furthest from the desired radius.
        pub fn feedback(&self) -> (Vector3<f64>, f64, usize) {
            let axis = if (self.desired_radius - self.semi_axes[0]) >= (self.desired_radius - self.semi_axes[1]) { 0 } else { 1 };
            (self.centre, if axis == 0 { 0.0 } else { std::f64::consts::FRAC_PI_2 }, axis)
        }

        /// Whether both semi-axes are within tolerance of the desired radius.
        pub fn reached(&self) -> bool {
            self.semi_axes.iter().all(|a| (self.desired_radius - a) <= self.tolerance)
        }
    }

    /// The leaves of the example: four rollout states over one straight-stroke skill.
    #[derive(Debug, Clone)]
    pub struct RollingTask {
        /// The stroke skill (learned once; every primitive generalises it).
        pub model: CartesianModel,
        /// Home pose.
        pub home: Pose,
        /// Rolling height above the dough centre \[m\] (negative presses into it).
        pub press_depth: f64,
        /// Stroke length \[m\].
        pub stroke: f64,
        /// The dough (vision stand-in).
        pub dough: Dough,
        /// Current reference.
        pub reference: CartesianOutput,
        /// Completed passes.
        pub passes: usize,
        /// Ticks so far.
        pub ticks: usize,
        dmps: [CartesianDmp; 4],
        active: [bool; 4],
        goals: [Pose; 4],
        axis: usize,
    }

    impl RollingTask {
        /// A task at `home` with the given stroke skill and dough.
        pub fn new(model: CartesianModel, home: Pose, dough: Dough, stroke: f64, config: &DmpConfig) -> Result<RollingTask, Error> {
            let d = CartesianDmp::new(&model, config)?;
            Ok(RollingTask {
                dmps: [d.clone(), d.clone(), d.clone(), d],
                model,
                home,
                press_depth: 0.0,
                stroke,
                dough,
                reference: CartesianOutput { position: home.position, orientation: home.orientation, ..CartesianOutput::default() },
                passes: 0,
                ticks: 0,
                active: [false; 4],
                goals: [home; 4],
                axis: 0,
            })
        }

        /// Goal of a primitive: APPROACH reads the vision feedback (P_st, direction) for the pass;
        /// the rolling strokes keep that direction; RETURN goes home.
        fn plan(&mut self, id: u16) -> Pose {
            if id == APPROACH {
                self.axis = self.dough.feedback().2;
            }
            let p_st = self.dough.feedback().0;
            let dir = if self.axis == 0 { 0.0 } else { std::f64::consts::FRAC_PI_2 };
            let along = Vector3::new(dir.cos(), dir.sin(), 0.0);
            let contact = p_st + Vector3::new(0.0, 0.0, self.press_depth);
            match id {
                APPROACH => Pose {
                    position: contact - along * (0.5 * self.stroke),
                    orientation: quat::exp_half(&(Vector3::z() * (0.5 * dir))) * self.home.orientation,
                },
                ROLL_FORWARD => Pose { position: contact + along * (0.5 * self.stroke), orientation: self.reference.orientation },
                ROLL_BACK => Pose { position: contact - along * (0.5 * self.stroke), orientation: self.reference.orientation },
                _ => self.home,
            }
        }
    }

    impl Leaves for RollingTask {
        fn condition(&mut self, id: u16) -> bool {
            id == SHAPE_REACHED && self.dough.reached()
        }

        fn action(&mut self, id: u16) -> NodeStatus {
            let k = id as usize;
            if k >= 4 {
                return NodeStatus::Failure;
            }
            self.ticks += 1;
            if !self.active[k] {
                self.goals[k] = self.plan(id);
                let start = Pose { position: self.reference.position, orientation: self.reference.orientation };
                if self.dmps[k].reset(&self.model, &start, &self.reference.velocity, &self.reference.angular_velocity, &self.goals[k]).is_err() {
                    return NodeStatus::Failure;
                }
                self.active[k] = true;
            }
            let input = CartesianInput::fixed(&self.goals[k]);
            match self.dmps[k].step(&self.model, &input, &mut self.reference) {
                Status::Working => NodeStatus::Running,
                Status::NonFinite => NodeStatus::Failure,
                Status::Finished => {
                    self.active[k] = false;
                    if id == ROLL_BACK {
                        // The pass stretched the dough along the rolled axis.
                        let a = &mut self.dough.semi_axes[self.axis];
                        *a += self.dough.stretch * (self.dough.desired_radius - *a);
                    }
                    if id == RETURN {
                        self.passes += 1;
                    }
                    NodeStatus::Success
                }
            }
        }
    }
}
