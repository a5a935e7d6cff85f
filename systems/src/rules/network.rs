//! Network descriptions and their compiled form: flat arrays, one pass per step.
//!
//! Node order is activation order. A link is recurrent when its target does not come after its
//! source; activating nodes in order *in place* on one state array gives exactly the spec's
//! semantics: a forward link reads a value already updated this pass, a recurrent link reads the
//! value its source kept from the previous step.

use crate::base::components::{TeamBrain, TeamState};
use crate::base::config::FieldError;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// What a node is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeKind {
    Input,
    Hidden,
    Output,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeDesc {
    pub id: u32,
    pub kind: NodeKind,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkDesc {
    pub source: u32,
    pub target: u32,
    pub weight: f32,
}

/// One output mode: the nodes whose values are `turn` and `thrust`, and its preference neuron.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeDesc {
    pub turn: u32,
    pub thrust: u32,
    #[serde(default)]
    pub preference: Option<u32>,
}

/// How the mode that drives an agent is chosen each step.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Arbitration {
    /// The mode with the highest preference output (ties: the lower mode). One mode: always it.
    #[default]
    Preference,
    /// The task picks the mode (Fight = 0, Flight = 1).
    Multitask,
    /// Probabilistic arbitration: mode `m` with probability proportional to
    /// `exp(pref_m / temperature)`, drawn from the agent's own generator (see
    /// [`NetCode::draw_mode`]). One mode: always it, with no draw.
    Softmax {
        #[serde(default = "default_temperature")]
        temperature: f32,
    },
}

/// The spec's temperature of probabilistic arbitration.
pub const DEFAULT_TEMPERATURE: f32 = 0.25;

fn default_temperature() -> f32 {
    DEFAULT_TEMPERATURE
}

impl Arbitration {
    /// Softmax arbitration at the spec's temperature, 0.25.
    pub fn softmax() -> Self {
        Arbitration::Softmax {
            temperature: DEFAULT_TEMPERATURE,
        }
    }

    /// Whether the mode is chosen from preference outputs (so every mode of a network with
    /// more than one needs one).
    pub fn reads_preferences(self) -> bool {
        !matches!(self, Arbitration::Multitask)
    }

    /// Checks the arbitration's own parameters; the field is relative to the arbitration.
    pub fn validate(self) -> Result<(), FieldError> {
        if let Arbitration::Softmax { temperature } = self
            && !(temperature.is_finite() && temperature > 0.0)
        {
            return Err(FieldError::new(
                "temperature",
                format!("{temperature} is not a temperature: it must be finite and > 0"),
            ));
        }
        Ok(())
    }
}

/// A network as data: nodes in activation order (inputs first), links, modes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkDesc {
    pub nodes: Vec<NodeDesc>,
    pub links: Vec<LinkDesc>,
    pub modes: Vec<ModeDesc>,
    #[serde(default)]
    pub arbitration: Arbitration,
}

/// Largest network the engine accepts (nodes and links), so a hostile file cannot exhaust memory.
pub const MAX_NODES: usize = 100_000;
pub const MAX_LINKS: usize = 1_000_000;
/// Most modes a network may have (a mode's index must fit the action's `u8`).
pub const MAX_MODES: usize = 255;
/// Largest weight magnitude accepted.
pub const MAX_WEIGHT: f32 = 1e6;

/// A compiled mode: indices into the node order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompiledMode {
    pub turn: u32,
    pub thrust: u32,
    pub preference: Option<u32>,
}

/// A network compiled into flat arrays, shared by every agent that uses it.
#[derive(Clone, Debug, PartialEq)]
pub struct CompiledNetwork {
    n_inputs: usize,
    n_nodes: usize,
    /// For non-input node `n_inputs + j`, its links are `link_start[j]..link_start[j + 1]`.
    n_links: usize,
    /// Everything one activation reads, in one allocation (see [`NetCode`]).
    code: Vec<u32>,
    modes: Vec<CompiledMode>,
    arbitration: Arbitration,
    /// Output values reported in traces: per mode turn, thrust, then preference if any.
    reported: Vec<u32>,
}

/// Refuses networks larger than the engine accepts, naming `nodes` or `links`.
pub fn check_sizes(nodes: usize, links: usize) -> Result<(), FieldError> {
    if nodes > MAX_NODES {
        return Err(FieldError::new(
            "nodes",
            format!("{nodes} nodes: at most {MAX_NODES} are allowed"),
        ));
    }
    if links > MAX_LINKS {
        return Err(FieldError::new(
            "links",
            format!("{links} links: at most {MAX_LINKS} are allowed"),
        ));
    }
    Ok(())
}

impl NetworkDesc {
    /// Validates the description against a task's input count and compiles it.
    pub fn compile(&self, n_inputs: usize) -> Result<CompiledNetwork, FieldError> {
        check_sizes(self.nodes.len(), self.links.len())?;
        let inputs = self
            .nodes
            .iter()
            .filter(|n| n.kind == NodeKind::Input)
            .count();
        if inputs != n_inputs {
            return Err(FieldError::new(
                "nodes",
                format!("the network has {inputs} input nodes but the task provides {n_inputs}"),
            ));
        }
        let mut index = HashMap::with_capacity(self.nodes.len());
        for (i, n) in self.nodes.iter().enumerate() {
            if (n.kind == NodeKind::Input) != (i < n_inputs) {
                return Err(FieldError::new(
                    format!("nodes[{i}]"),
                    "input nodes must come first, before every hidden and output node",
                ));
            }
            if index.insert(n.id, i).is_some() {
                return Err(FieldError::new(
                    format!("nodes[{i}].id"),
                    format!("duplicate node id {}", n.id),
                ));
            }
        }
        let n_nodes = self.nodes.len();
        let node = |field: String, id: u32| -> Result<usize, FieldError> {
            index
                .get(&id)
                .copied()
                .ok_or_else(|| FieldError::new(field, format!("no node has id {id}")))
        };
        let mut per_target: Vec<Vec<(u32, f32)>> = vec![Vec::new(); n_nodes - n_inputs];
        for (i, l) in self.links.iter().enumerate() {
            let s = node(format!("links[{i}].source"), l.source)?;
            let t = node(format!("links[{i}].target"), l.target)?;
            if t < n_inputs {
                return Err(FieldError::new(
                    format!("links[{i}].target"),
                    format!(
                        "node {} is an input; links cannot lead into inputs",
                        l.target
                    ),
                ));
            }
            if !l.weight.is_finite() || l.weight.abs() > MAX_WEIGHT {
                return Err(FieldError::new(
                    format!("links[{i}].weight"),
                    format!(
                        "{} is not a finite weight within [-{MAX_WEIGHT}, {MAX_WEIGHT}]",
                        crate::base::config::shown_f32(l.weight)
                    ),
                ));
            }
            per_target[t - n_inputs].push((s as u32, l.weight));
        }
        if self.modes.is_empty() {
            return Err(FieldError::new(
                "modes",
                "a network needs at least one mode",
            ));
        }
        if self.modes.len() > MAX_MODES {
            return Err(FieldError::new(
                "modes",
                format!(
                    "{} modes: at most {MAX_MODES} are allowed",
                    self.modes.len()
                ),
            ));
        }
        let mut modes = Vec::with_capacity(self.modes.len());
        let mut reported = Vec::new();
        for (m, md) in self.modes.iter().enumerate() {
            let out = |name: &str, id: u32| -> Result<u32, FieldError> {
                let field = format!("modes[{m}].{name}");
                let i = node(field.clone(), id)?;
                if self.nodes[i].kind != NodeKind::Output {
                    return Err(FieldError::new(
                        field,
                        format!("node {id} is not an output node"),
                    ));
                }
                Ok(i as u32)
            };
            let cm = CompiledMode {
                turn: out("turn", md.turn)?,
                thrust: out("thrust", md.thrust)?,
                preference: md.preference.map(|p| out("preference", p)).transpose()?,
            };
            reported.push(cm.turn);
            reported.push(cm.thrust);
            reported.extend(cm.preference);
            modes.push(cm);
        }
        self.arbitration
            .validate()
            .map_err(|e| FieldError::new(format!("arbitration.{}", e.field), e.message))?;
        if self.arbitration.reads_preferences() && modes.len() > 1 {
            if let Some(m) = modes.iter().position(|m| m.preference.is_none()) {
                return Err(FieldError::new(
                    format!("modes[{m}].preference"),
                    "with more than one mode and preference or softmax arbitration every mode needs a preference output",
                ));
            }
        } else if self.arbitration == Arbitration::Multitask && modes.len() < 2 {
            return Err(FieldError::new(
                "modes",
                "multitask arbitration needs one mode per task (Fight = 0, Flight = 1): at least 2",
            ));
        }
        let mut link_start = Vec::with_capacity(per_target.len() + 1);
        let mut links: Vec<(u32, f32)> = Vec::with_capacity(self.links.len());
        link_start.push(0);
        for l in &per_target {
            links.extend_from_slice(l);
            link_start.push(links.len() as u32);
        }
        let code = NetCode::encode(
            n_inputs,
            n_nodes,
            &link_start,
            &links,
            &modes,
            self.arbitration,
        );
        Ok(CompiledNetwork {
            n_inputs,
            n_nodes,
            n_links: links.len(),
            code,
            modes,
            arbitration: self.arbitration,
            reported,
        })
    }
}

impl CompiledNetwork {
    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }
    /// Length of an agent's state array.
    pub fn n_nodes(&self) -> usize {
        self.n_nodes
    }
    pub fn n_links(&self) -> usize {
        self.n_links
    }
    pub fn modes(&self) -> &[CompiledMode] {
        &self.modes
    }
    pub fn arbitration(&self) -> Arbitration {
        self.arbitration
    }

    /// The network's code, as the think stage reads it.
    pub fn code(&self) -> NetCode<'_> {
        NetCode(&self.code)
    }

    /// The inputs some link reads, as bits (bit `i` for input `i`; every bit from 64 on when
    /// there are more than 64 inputs). Only links read inputs (a mode's outputs are output
    /// nodes), so an input without a bit here changes nothing the network computes.
    pub fn input_reads(&self) -> u64 {
        if self.n_inputs > 64 {
            return u64::MAX;
        }
        let (n_inputs, _, _, links) = self.code().layout();
        links
            .chunks_exact(2)
            .map(|pair| pair[0] as usize)
            .filter(|&s| s < n_inputs)
            .fold(0, |reads, s| reads | 1 << s)
    }

    /// The code's words, for packing many networks into one arena.
    pub fn code_words(&self) -> &[u32] {
        &self.code
    }

    /// One pass: inputs are copied into the state, then every other node in order.
    #[inline]
    pub fn activate(&self, state: &mut [f32], inputs: &[f32]) {
        self.code().activate(state, inputs)
    }

    /// The mode that drives the agent this step, from the activated state, without a draw:
    /// under softmax arbitration, the most probable mode (see [`NetCode::choose_mode`]).
    #[inline]
    pub fn choose_mode(&self, state: impl NodeValues, task_index: usize) -> usize {
        self.code().choose_mode(state, task_index)
    }

    /// The mode that drives the agent this step, drawing from the agent's generator under
    /// softmax arbitration (see [`NetCode::draw_mode`]).
    #[inline]
    pub fn draw_mode(
        &self,
        state: impl NodeValues,
        task_index: usize,
        rng: &mut impl rand::Rng,
    ) -> usize {
        self.code().draw_mode(state, task_index, rng)
    }

    /// `(turn, thrust)` of mode `m` from the activated state.
    #[inline]
    pub fn mode_outputs(&self, state: impl NodeValues, m: usize) -> (f32, f32) {
        self.code().mode_outputs(state, m)
    }

    /// Output values in trace order: per mode turn, thrust, and preference if any.
    pub fn reported_outputs(&self, state: impl NodeValues) -> Vec<f32> {
        self.reported
            .iter()
            .map(|&i| state.value(i as usize))
            .collect()
    }
}

/// Agents activated together by [`NetCode::activate_lanes`]: the four monsters of a team.
pub const LANES: usize = 4;

/// Read access to one agent's node values: its own array, or its lane of a team's
/// interleaved array.
pub trait NodeValues: Copy {
    fn value(self, node: usize) -> f32;
}

impl NodeValues for &[f32] {
    #[inline]
    fn value(self, node: usize) -> f32 {
        self[node]
    }
}

impl<const N: usize> NodeValues for &[f32; N] {
    #[inline]
    fn value(self, node: usize) -> f32 {
        self[node]
    }
}

impl NodeValues for &Vec<f32> {
    #[inline]
    fn value(self, node: usize) -> f32 {
        self[node]
    }
}

impl TeamBrain {
    /// The outputs the trace reports for the monster in `slot`.
    pub fn reported_outputs(&self, net: &CompiledNetwork, slot: usize) -> Vec<f32> {
        match &self.state {
            TeamState::Lanes(s) => net.reported_outputs(Lane(s, slot)),
            TeamState::Slots(s) => net.reported_outputs(&s[slot]),
        }
    }
}

/// One lane of an interleaved state (see [`NetCode::activate_lanes`]).
#[derive(Clone, Copy)]
pub struct Lane<'a>(pub &'a [[f32; LANES]], pub usize);

impl NodeValues for Lane<'_> {
    #[inline]
    fn value(self, node: usize) -> f32 {
        self.0[node][self.1]
    }
}

const HEADER: usize = 7;
const NO_PREFERENCE: u32 = u32::MAX;
const ARB_PREFERENCE: u32 = 0;
const ARB_MULTITASK: u32 = 1;
const ARB_SOFTMAX: u32 = 2;

/// A compiled network's code: one flat run of words holding everything an activation reads, so
/// a batch can pack all its networks into one arena, in the order agents use them.
///
/// Layout: `[n_inputs, n_nodes, n_modes, arbitration, links_at, modes_at, temperature bits]`
/// (arbitration 0 preference, 1 multitask, 2 softmax; the temperature word is 0 unless softmax),
/// then for every non-input node the start of its links (and one end marker), then the links as
/// `(source index, weight bits)` pairs, then per mode `(turn, thrust, preference or u32::MAX)`.
#[derive(Clone, Copy, Debug)]
pub struct NetCode<'a>(pub &'a [u32]);

impl<'a> NetCode<'a> {
    /// Whether `GroupScratch::choose` makes this network's choices (one mode, or preference
    /// arbitration): the mode needs no draw and no task.
    #[inline]
    pub fn group_chooses(self) -> bool {
        self.0[2] <= 1 || self.0[3] == ARB_PREFERENCE
    }

    fn encode(
        n_inputs: usize,
        n_nodes: usize,
        link_start: &[u32],
        links: &[(u32, f32)],
        modes: &[CompiledMode],
        arbitration: Arbitration,
    ) -> Vec<u32> {
        let links_at = HEADER + link_start.len();
        let modes_at = links_at + 2 * links.len();
        let mut code = Vec::with_capacity(modes_at + 3 * modes.len());
        let (arb, temperature) = match arbitration {
            Arbitration::Preference => (ARB_PREFERENCE, 0),
            Arbitration::Multitask => (ARB_MULTITASK, 0),
            Arbitration::Softmax { temperature } => (ARB_SOFTMAX, temperature.to_bits()),
        };
        code.extend([
            n_inputs as u32,
            n_nodes as u32,
            modes.len() as u32,
            arb,
            links_at as u32,
            modes_at as u32,
            temperature,
        ]);
        code.extend_from_slice(link_start);
        for &(s, w) in links {
            code.push(s);
            code.push(w.to_bits());
        }
        for m in modes {
            code.extend([m.turn, m.thrust, m.preference.unwrap_or(NO_PREFERENCE)]);
        }
        code
    }

    /// What an activation reads: inputs, nodes, every non-input node's link start (and the end
    /// marker), and the links as (source, weight bits) pairs.
    #[inline(always)]
    pub(crate) fn layout(self) -> (usize, usize, &'a [u32], &'a [u32]) {
        let c = self.0;
        let links_at = c[4] as usize;
        let modes_at = c[5] as usize;
        (
            c[0] as usize,
            c[1] as usize,
            &c[HEADER..links_at],
            &c[links_at..modes_at],
        )
    }

    /// One pass: inputs are copied into the state, then every other node in order computes
    /// `tanh(sum of weight * source value)`, links summed in description order, each product
    /// added with one rounding (`mul_add`). (The think stage runs it through
    /// [`crate::fast::wide::activate_one_on`], compiled with the processor's FMA.)
    #[inline]
    pub fn activate(self, state: &mut [f32], inputs: &[f32]) {
        self.activate_inline(state, inputs)
    }

    /// [`NetCode::activate`], always inlined (so a caller compiled with FMA gets FMA).
    #[inline(always)]
    pub(crate) fn activate_inline(self, state: &mut [f32], inputs: &[f32]) {
        let (n_inputs, n_nodes, starts, links) = self.layout();
        debug_assert_eq!(state.len(), n_nodes);
        state[..n_inputs].copy_from_slice(&inputs[..n_inputs]);
        for (j, range) in starts.windows(2).enumerate() {
            let mut sum = 0.0f32;
            for pair in links[2 * range[0] as usize..2 * range[1] as usize].chunks_exact(2) {
                sum = f32::from_bits(pair[1]).mul_add(state[pair[0] as usize], sum);
            }
            state[n_inputs + j] = crate::base::math::tanh(sum);
        }
    }

    /// [`NetCode::activate`] for [`LANES`] agents that share this network, their node values
    /// interleaved (`state[node][lane]`). Each lane computes exactly what `activate` computes
    /// for it, the same products summed in the same order, so the results are the same bits;
    /// the lanes only share the loop, which hides the latency of each node's serial sum and
    /// `tanh` behind the other lanes' work.
    #[inline]
    pub fn activate_lanes(self, state: &mut [[f32; LANES]], inputs: &[[f32; LANES]]) {
        self.activate_lanes_inline(state, inputs)
    }

    /// [`NetCode::activate_lanes`], always inlined (so a caller compiled with FMA gets FMA).
    #[inline(always)]
    pub(crate) fn activate_lanes_inline(self, state: &mut [[f32; LANES]], inputs: &[[f32; LANES]]) {
        let (n_inputs, n_nodes, starts, links) = self.layout();
        debug_assert_eq!(state.len(), n_nodes);
        state[..n_inputs].copy_from_slice(&inputs[..n_inputs]);
        for (j, range) in starts.windows(2).enumerate() {
            let mut sum = [0.0f32; LANES];
            for pair in links[2 * range[0] as usize..2 * range[1] as usize].chunks_exact(2) {
                let w = f32::from_bits(pair[1]);
                let src = state[pair[0] as usize];
                for l in 0..LANES {
                    sum[l] = w.mul_add(src[l], sum[l]);
                }
            }
            state[n_inputs + j] = crate::base::math::tanh_lanes(sum);
        }
    }

    #[inline]
    pub(crate) fn mode(self, m: usize) -> (usize, usize, Option<usize>) {
        let at = self.0[5] as usize + 3 * m;
        let p = self.0[at + 2];
        (
            self.0[at] as usize,
            self.0[at + 1] as usize,
            (p != NO_PREFERENCE).then_some(p as usize),
        )
    }

    #[inline]
    fn preference(self, state: impl NodeValues, m: usize) -> f32 {
        self.mode(m).2.map_or(0.0, |p| state.value(p))
    }

    /// The mode with the highest preference (ties: the lower mode; NaN never wins).
    #[inline]
    fn best_mode(self, state: impl NodeValues) -> usize {
        let n_modes = self.0[2] as usize;
        let mut best = 0;
        let mut best_pref = f32::NEG_INFINITY;
        for m in 0..n_modes {
            let p = self.preference(state, m);
            if p > best_pref {
                best = m;
                best_pref = p;
            }
        }
        best
    }

    /// The mode that drives the agent this step, without a draw: the task's mode for multitask
    /// networks, otherwise the highest preference (ties: the lower mode; NaN never wins). Under
    /// softmax arbitration this is the most probable mode, what [`NetCode::draw_mode`] picks
    /// most often; the world always draws.
    #[inline]
    pub fn choose_mode(self, state: impl NodeValues, task_index: usize) -> usize {
        if self.0[3] == ARB_MULTITASK {
            return task_index.min(self.0[2] as usize - 1);
        }
        self.best_mode(state)
    }

    /// The mode that drives the agent this step, as the think stage picks it: like
    /// [`NetCode::choose_mode`] for preference and multitask arbitration (no draw), and for
    /// softmax arbitration a draw from `rng`:
    ///
    /// - one mode: mode 0, nothing drawn;
    /// - otherwise exactly one `f64` uniform in [0, 1) is drawn, `u`. With `max` the largest
    ///   preference that is not NaN, every mode gets the weight
    ///   `w_m = exp((pref_m - max) / temperature)` (in f64; proportional to
    ///   `exp(pref_m / temperature)`; a NaN preference weighs 0), and the mode is the first whose
    ///   running sum of weights exceeds `u * sum(w)`; rounding past the end picks the last mode
    ///   with a positive weight. Every preference NaN: mode 0.
    ///
    /// `exp` is [`crate::base::math::exp`], pure arithmetic, so a draw is the same on every platform.
    #[inline(always)]
    pub fn draw_mode(
        self,
        state: impl NodeValues,
        task_index: usize,
        rng: &mut impl rand::Rng,
    ) -> usize {
        match self.0[3] {
            ARB_MULTITASK => task_index.min(self.0[2] as usize - 1),
            ARB_SOFTMAX => self.softmax_mode(state, rng),
            _ => self.best_mode(state),
        }
    }

    // Out of line, so the preference path of the think loop stays as small as before.
    #[inline(never)]
    fn softmax_mode(self, state: impl NodeValues, rng: &mut impl rand::Rng) -> usize {
        let n_modes = self.0[2] as usize;
        if n_modes == 1 {
            return 0;
        }
        let u: f64 = rng.random();
        let temperature = f32::from_bits(self.0[6]) as f64;
        let mut max = f32::NEG_INFINITY;
        for m in 0..n_modes {
            max = max.max(self.preference(state, m));
        }
        if max.is_nan() || max == f32::NEG_INFINITY {
            return 0;
        }
        let weight = |m: usize| {
            let p = self.preference(state, m);
            if p.is_nan() {
                0.0
            } else {
                crate::base::math::exp((p as f64 - max as f64) / temperature)
            }
        };
        let total: f64 = (0..n_modes).map(weight).sum();
        let r = u * total;
        let mut running = 0.0;
        let mut last = 0;
        for m in 0..n_modes {
            let w = weight(m);
            if w > 0.0 {
                running += w;
                last = m;
                if r < running {
                    return m;
                }
            }
        }
        last
    }

    /// `(turn, thrust)` of mode `m` from the activated state.
    #[inline]
    pub fn mode_outputs(self, state: impl NodeValues, m: usize) -> (f32, f32) {
        let (t, th, _) = self.mode(m);
        (state.value(t), state.value(th))
    }
}

/// A random network of a given shape, for benchmarks and tests: `hidden` hidden nodes, one mode,
/// `links` links of which `recurrent` are recurrent (target not after source).
pub fn random_network(
    rng: &mut impl rand::Rng,
    n_inputs: usize,
    hidden: usize,
    links: usize,
    recurrent: usize,
) -> NetworkDesc {
    let mut nodes: Vec<NodeDesc> = (0..n_inputs)
        .map(|i| NodeDesc {
            id: i as u32,
            kind: NodeKind::Input,
        })
        .collect();
    for h in 0..hidden {
        nodes.push(NodeDesc {
            id: (n_inputs + h) as u32,
            kind: NodeKind::Hidden,
        });
    }
    let turn = (n_inputs + hidden) as u32;
    nodes.push(NodeDesc {
        id: turn,
        kind: NodeKind::Output,
    });
    nodes.push(NodeDesc {
        id: turn + 1,
        kind: NodeKind::Output,
    });
    let n = nodes.len();
    let recurrent = recurrent.min(links);
    let mut out = Vec::with_capacity(links);
    for k in 0..links {
        let (s, t) = if k < recurrent {
            // target at or before source, target not an input
            let t = rng.random_range(n_inputs..n);
            let s = rng.random_range(t..n);
            (s, t)
        } else {
            let t = rng.random_range(n_inputs..n);
            let s = rng.random_range(0..t);
            (s, t)
        };
        out.push(LinkDesc {
            source: nodes[s].id,
            target: nodes[t].id,
            weight: rng.random_range(-1.0..1.0),
        });
    }
    NetworkDesc {
        nodes,
        links: out,
        modes: vec![ModeDesc {
            turn,
            thrust: turn + 1,
            preference: None,
        }],
        arbitration: Arbitration::Preference,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn input_reads_are_the_inputs_some_link_leaves() {
        // tiny: both inputs have a link out; without input 1's, only input 0 is read.
        use rand::SeedableRng;
        assert_eq!(tiny().compile(2).unwrap().input_reads(), 0b11);
        let mut one = tiny();
        one.links.retain(|l| l.source != 1);
        assert_eq!(one.compile(2).unwrap().input_reads(), 0b01);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        for _ in 0..50 {
            let desc = random_network(&mut rng, 38, 4, 30, 5);
            let want = desc
                .links
                .iter()
                .filter(|l| l.source < 38)
                .fold(0u64, |r, l| r | 1 << l.source);
            assert_eq!(desc.compile(38).unwrap().input_reads(), want);
        }
    }

    pub(crate) fn tiny() -> NetworkDesc {
        // inputs 0,1; hidden 2; outputs 3,4
        NetworkDesc {
            nodes: vec![
                NodeDesc {
                    id: 0,
                    kind: NodeKind::Input,
                },
                NodeDesc {
                    id: 1,
                    kind: NodeKind::Input,
                },
                NodeDesc {
                    id: 2,
                    kind: NodeKind::Hidden,
                },
                NodeDesc {
                    id: 3,
                    kind: NodeKind::Output,
                },
                NodeDesc {
                    id: 4,
                    kind: NodeKind::Output,
                },
            ],
            links: vec![
                LinkDesc {
                    source: 0,
                    target: 2,
                    weight: 0.5,
                },
                LinkDesc {
                    source: 2,
                    target: 3,
                    weight: 2.0,
                },
                LinkDesc {
                    source: 3,
                    target: 2,
                    weight: 1.0,
                }, // recurrent
                LinkDesc {
                    source: 1,
                    target: 4,
                    weight: -1.0,
                },
            ],
            modes: vec![ModeDesc {
                turn: 3,
                thrust: 4,
                preference: None,
            }],
            arbitration: Arbitration::Preference,
        }
    }

    #[test]
    fn forward_links_cross_the_network_in_one_pass_and_recurrent_links_read_the_previous_step() {
        let net = tiny().compile(2).unwrap();
        let mut s = vec![0.0; 5];
        net.activate(&mut s, &[1.0, 0.5]);
        let t = crate::base::math::tanh;
        let h = t(0.5);
        let o = t(2.0 * h);
        assert!((s[2] - h).abs() < 1e-5);
        assert!((s[3] - o).abs() < 1e-5);
        assert!((s[4] - (-0.5f32).tanh()).abs() < 1e-5);
        net.activate(&mut s, &[1.0, 0.5]);
        let h2 = t(0.5f32 + 1.0 * o);
        assert_eq!(s[2], h2);
        assert_eq!(s[3], t(2.0 * h2));
    }

    #[test]
    fn compile_rejects_bad_networks_naming_the_field() {
        let mut d = tiny();
        d.links[1].target = 99;
        assert_eq!(d.compile(2).unwrap_err().field, "links[1].target");
        let mut d = tiny();
        d.links[0].weight = f32::NAN;
        assert_eq!(d.compile(2).unwrap_err().field, "links[0].weight");
        assert_eq!(tiny().compile(38).unwrap_err().field, "nodes");
        let mut d = tiny();
        d.nodes[3].id = 2;
        assert_eq!(d.compile(2).unwrap_err().field, "nodes[3].id");
        let mut d = tiny();
        d.links[0].target = 1;
        assert_eq!(d.compile(2).unwrap_err().field, "links[0].target");
        let mut d = tiny();
        d.modes[0].turn = 2;
        assert_eq!(d.compile(2).unwrap_err().field, "modes[0].turn");
    }

    #[test]
    fn preference_arbitration_picks_highest_and_ties_go_to_the_lower_mode() {
        let mut d = tiny();
        d.nodes.push(NodeDesc {
            id: 5,
            kind: NodeKind::Output,
        });
        d.nodes.push(NodeDesc {
            id: 6,
            kind: NodeKind::Output,
        });
        d.modes = vec![
            ModeDesc {
                turn: 3,
                thrust: 4,
                preference: Some(5),
            },
            ModeDesc {
                turn: 4,
                thrust: 3,
                preference: Some(6),
            },
        ];
        let net = d.compile(2).unwrap();
        let mut s = vec![0.0, 0.0, 0.0, 0.1, 0.2, 0.3, 0.3];
        assert_eq!(net.choose_mode(&s, 0), 0);
        s[6] = 0.31;
        assert_eq!(net.choose_mode(&s, 0), 1);
        s[5] = f32::NAN;
        assert_eq!(net.choose_mode(&s, 0), 1);
        assert_eq!(net.mode_outputs(&s, 1), (0.2, 0.1));
        assert_eq!(net.reported_outputs(&s).len(), 6);
    }

    /// `tiny()` with three modes over outputs 3 and 4, preference outputs 5, 6, 7.
    pub(crate) fn three_modes(arbitration: Arbitration) -> CompiledNetwork {
        let mut d = tiny();
        for id in 5..8 {
            d.nodes.push(NodeDesc {
                id,
                kind: NodeKind::Output,
            });
        }
        d.modes = (0..3)
            .map(|m| ModeDesc {
                turn: 3 + (m % 2),
                thrust: 4 - (m % 2),
                preference: Some(5 + m),
            })
            .collect();
        d.arbitration = arbitration;
        d.compile(2).unwrap()
    }

    pub(crate) fn rng(seed: u64) -> rand_pcg::Pcg64Mcg {
        use rand::SeedableRng;
        rand_pcg::Pcg64Mcg::seed_from_u64(seed)
    }

    #[test]
    fn argmax_arbitration_draws_nothing_and_agrees_with_choose_mode() {
        let net = three_modes(Arbitration::Preference);
        let mut r = rng(1);
        let before = r.clone();
        for prefs in [
            [0.1, 0.5, 0.2],
            [0.9, 0.5, 0.2],
            [0.1, 0.5, 0.7],
            [0.3, 0.3, 0.3],
        ] {
            let s = [0.0, 0.0, 0.0, 0.0, 0.0, prefs[0], prefs[1], prefs[2]];
            let best = (0..3).fold(0, |b, m| if prefs[m] > prefs[b] { m } else { b });
            assert_eq!(net.draw_mode(&s, 0, &mut r), best);
            assert_eq!(net.choose_mode(&s, 1), best);
        }
        assert_eq!(format!("{r:?}"), format!("{before:?}"));
    }

    #[test]
    fn multitask_arbitration_picks_the_mode_of_the_task() {
        let net = three_modes(Arbitration::Multitask);
        let mut r = rng(2);
        let s = [0.0, 0.0, 0.0, 0.0, 0.0, 0.9, -0.9, 0.0];
        for (task, mode) in [(0, 0), (1, 1)] {
            assert_eq!(net.choose_mode(&s, task), mode);
            assert_eq!(net.draw_mode(&s, task, &mut r), mode);
        }
        // A multitask network needs a mode for each task.
        let mut d = tiny();
        d.arbitration = Arbitration::Multitask;
        assert_eq!(d.compile(2).unwrap_err().field, "modes");
    }

    #[test]
    fn softmax_arbitration_draws_modes_with_probability_proportional_to_exp_pref_over_temperature()
    {
        for (temperature, prefs) in [
            (0.25f32, [0.1f32, 0.3, -0.2]),
            (0.25, [0.0, 0.0, 0.0]),
            (1.0, [0.9, -0.9, 0.5]),
            (0.05, [0.1, 0.2, 0.15]),
        ] {
            let net = three_modes(Arbitration::Softmax { temperature });
            let s = [0.0, 0.0, 0.0, 0.0, 0.0, prefs[0], prefs[1], prefs[2]];
            let e: Vec<f64> = prefs
                .iter()
                .map(|&p| (p as f64 / temperature as f64).exp())
                .collect();
            let sum: f64 = e.iter().sum();
            let mut r = rng(3);
            let n = 200_000;
            let mut count = [0usize; 3];
            for _ in 0..n {
                count[net.draw_mode(&s, 0, &mut r)] += 1;
            }
            for m in 0..3 {
                let p = e[m] / sum;
                let f = count[m] as f64 / n as f64;
                // Four standard errors.
                let tol = 4.0 * (p * (1.0 - p) / n as f64).sqrt() + 1e-9;
                assert!(
                    (f - p).abs() <= tol,
                    "T {temperature} {prefs:?}: mode {m} {f} vs {p}"
                );
            }
            // Without a draw, the most probable mode.
            let best = (0..3).fold(0, |b, m| if e[m] > e[b] { m } else { b });
            assert_eq!(net.choose_mode(&s, 0), best);
        }
    }

    #[test]
    fn softmax_arbitration_draws_one_number_per_choice_and_none_for_one_mode() {
        use rand::Rng;
        let net = three_modes(Arbitration::softmax());
        let s = [0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3];
        let (mut a, mut b) = (rng(4), rng(4));
        net.draw_mode(&s, 0, &mut a);
        let _: f64 = b.random();
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
        // A NaN preference never wins; all NaN is mode 0.
        let s = [0.0, 0.0, 0.0, 0.0, 0.0, f32::NAN, 0.2, f32::NAN];
        for _ in 0..100 {
            assert_eq!(net.draw_mode(&s, 0, &mut a), 1);
        }
        let s = [0.0, 0.0, 0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN];
        assert_eq!(net.draw_mode(&s, 0, &mut a), 0);
        // One mode: always it, nothing drawn.
        let mut d = tiny();
        d.arbitration = Arbitration::softmax();
        let one = d.compile(2).unwrap();
        let before = a.clone();
        assert_eq!(one.draw_mode(&[0.0; 5], 0, &mut a), 0);
        assert_eq!(format!("{a:?}"), format!("{before:?}"));
    }

    #[test]
    fn softmax_needs_preferences_and_a_positive_finite_temperature() {
        let mut d = tiny();
        d.nodes.push(NodeDesc {
            id: 5,
            kind: NodeKind::Output,
        });
        d.modes.push(ModeDesc {
            turn: 4,
            thrust: 3,
            preference: Some(5),
        });
        d.arbitration = Arbitration::softmax();
        assert_eq!(d.compile(2).unwrap_err().field, "modes[0].preference");
        d.modes[0].preference = Some(5);
        d.compile(2).unwrap();
        for t in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            d.arbitration = Arbitration::Softmax { temperature: t };
            assert_eq!(d.compile(2).unwrap_err().field, "arbitration.temperature");
        }
    }

    #[test]
    fn arbitration_reads_from_ron_with_the_default_temperature() {
        let a: Arbitration = ron::from_str("softmax(temperature: 0.5)").unwrap();
        assert_eq!(a, Arbitration::Softmax { temperature: 0.5 });
        let a: Arbitration = ron::from_str("softmax()").unwrap();
        assert_eq!(a, Arbitration::softmax());
        assert_eq!(
            ron::from_str::<Arbitration>("multitask").unwrap(),
            Arbitration::Multitask
        );
        let text = ron::to_string(&Arbitration::softmax()).unwrap();
        assert_eq!(
            ron::from_str::<Arbitration>(&text).unwrap(),
            Arbitration::softmax()
        );
    }

    /// `count` random networks of all the Battle inputs, network `k` with the (hidden nodes,
    /// links, recurrent links) of `size(k)`, compiled.
    pub(crate) fn compiled_random_networks(
        rng: &mut rand_pcg::Pcg64Mcg,
        count: usize,
        size: impl Fn(usize) -> (usize, usize, usize),
    ) -> Vec<CompiledNetwork> {
        (0..count)
            .map(|k| {
                let (hidden, links, recurrent) = size(k);
                random_network(rng, crate::base::N_INPUTS, hidden, links, recurrent)
                    .compile(crate::base::N_INPUTS)
                    .expect("a valid random network")
            })
            .collect()
    }
}
