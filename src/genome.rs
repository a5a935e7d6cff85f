//! Genomes (evolution.md, "Genome" and "Mutations"): a NEAT-style growing network, its Feature
//! Selective start, its mutations, and the network description it compiles into.
//!
//! Nodes keep a linear order: inputs, then hidden nodes in creation order, then outputs. A link
//! is recurrent when its target does not come after its source in that order. There is no
//! crossover, so genes need no alignment; innovation numbers and node ids still come from one
//! counter per run ([`Innovations`]) so that every gene of a run has a unique name.
//!
//! Every random choice comes from the generator passed in, in a fixed order, so the same seed
//! gives the same genomes.

use mmevo_systems::{
    Arbitration, FieldError, LinkDesc, MAX_MODES, MAX_WEIGHT, ModeDesc, NetworkDesc, NodeDesc,
    NodeKind,
};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};

/// A node: a stable id and its kind.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeGene {
    pub id: u32,
    pub kind: NodeKind,
}

/// A link gene. Disabled links stay in the genome (spliced links) but are not compiled.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkGene {
    pub innovation: u64,
    pub source: u32,
    pub target: u32,
    pub weight: f32,
    pub enabled: bool,
}

/// A genome: nodes in order (inputs, hidden in creation order, outputs), links, output modes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Genome {
    pub nodes: Vec<NodeGene>,
    pub links: Vec<LinkGene>,
    pub modes: Vec<ModeDesc>,
    #[serde(default)]
    pub arbitration: Arbitration,
}

/// One counter per run for link innovations and one for node ids (serde: saved in checkpoints).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Innovations {
    pub next_node: u32,
    pub next_link: u64,
}

impl Innovations {
    /// Counters for a run whose genomes have `n_inputs` inputs (ids `0..n_inputs`): the first
    /// new node gets id `n_inputs`, the first link innovation 0.
    pub fn new(n_inputs: usize) -> Self {
        Innovations {
            next_node: n_inputs as u32,
            next_link: 0,
        }
    }

    /// Moves the counters past every node id and innovation of `genome`, so genes created
    /// afterwards cannot collide with it (for genomes loaded from a file).
    pub fn observe(&mut self, genome: &Genome) {
        if let Some(max) = genome.nodes.iter().map(|n| n.id).max() {
            self.next_node = self.next_node.max(max.saturating_add(1));
        }
        if let Some(max) = genome.links.iter().map(|l| l.innovation).max() {
            self.next_link = self.next_link.max(max.saturating_add(1));
        }
    }

    /// A new node id. The counter stops at `u32::MAX` rather than wrapping: a run checks it
    /// against [`Innovations::NODE_ROOM`] after each generation's mutations and stops before
    /// any genome with a repeated id is played.
    fn node(&mut self) -> u32 {
        let id = self.next_node;
        self.next_node = self.next_node.saturating_add(1);
        id
    }

    /// A new link innovation (the counter stops at `u64::MAX`, checked as node ids are).
    fn link(&mut self) -> u64 {
        let i = self.next_link;
        self.next_link = self.next_link.saturating_add(1);
        i
    }

    /// The highest node counter a run may reach: below it, every id handed out was new (room
    /// is left for the nodes of one more genome).
    pub const NODE_ROOM: u32 = u32::MAX - 4 * mmevo_systems::MAX_NODES as u32;
    /// The highest link counter a run may reach.
    pub const LINK_ROOM: u64 = u64::MAX / 2;

    /// Whether ids ran out: the counters went past their room, so ids may have repeated.
    pub fn exhausted(&self) -> Option<String> {
        if self.next_node > Self::NODE_ROOM {
            Some(format!(
                "the run has handed out node ids up to {}, past the {} there are room for: \
                 node ids are exhausted (they are 32-bit), so the run cannot go on",
                self.next_node,
                Self::NODE_ROOM
            ))
        } else if self.next_link > Self::LINK_ROOM {
            Some(format!(
                "the run has handed out link innovations up to {}, past the {} there are room \
                 for: link innovations are exhausted, so the run cannot go on",
                self.next_link,
                Self::LINK_ROOM
            ))
        } else {
            None
        }
    }
}

/// Mutation rates (evolution.md, "Mutations" and "Output modes"). Every field has the spec's
/// default; the mode mutations are off (rate 0) unless a configuration turns them on.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MutationRates {
    /// Probability that a child's weights are perturbed.
    pub weight: f64,
    /// When they are, the probability that each link is perturbed.
    pub weight_link_probability: f64,
    /// Standard deviation of a perturbation.
    pub weight_sigma: f64,
    /// Probability of adding a link.
    pub add_link: f64,
    /// Probability of splicing a hidden node into a link.
    pub splice: f64,
    /// Probability of MM(P): a new mode whose outputs each read the same output of the last mode.
    pub new_mode_previous: f64,
    /// Probability of MM(R): a new mode whose outputs each read a random non-output node.
    pub new_mode_random: f64,
    /// Probability of MM(D): a new mode that duplicates the incoming links of a random mode.
    pub new_mode_duplicate: f64,
    /// The restriction: a new mode only while the least-used mode drove at least
    /// `1 / (restriction_factor * modes)` of the steps of the genome's evaluation.
    pub restrict_new_mode: bool,
    /// The cap: no new mode once a genome has this many.
    pub max_modes: usize,
    /// Probability of deleting the least-used mode (only when a genome has more than one).
    pub delete_mode: f64,
    /// A new link's weight is uniform in `[-add_link_weight, add_link_weight]` (the spec: 1).
    pub add_link_weight: f32,
    /// The weight of the link into a spliced node (the spec: 1; the link out keeps the old
    /// weight).
    pub splice_weight: f32,
    /// MM(P) and MM(R) links' weights are uniform in `[-new_mode_weight, new_mode_weight]` (the
    /// spec: 2).
    pub new_mode_weight: f32,
    /// A new preference output's link weight is uniform in
    /// `[-preference_weight, preference_weight]` (the spec: 1).
    pub preference_weight: f32,
    /// The restriction's factor: a new mode only while the least-used mode drove at least
    /// `1 / (restriction_factor * modes)` of the steps (the spec: 10).
    pub restriction_factor: u32,
}

impl Default for MutationRates {
    fn default() -> Self {
        MutationRates {
            weight: 0.9,
            weight_link_probability: 0.5,
            weight_sigma: 0.5,
            add_link: 0.6,
            splice: 0.3,
            new_mode_previous: 0.0,
            new_mode_random: 0.0,
            new_mode_duplicate: 0.0,
            restrict_new_mode: false,
            max_modes: MAX_MODES,
            delete_mode: 0.0,
            add_link_weight: 1.0,
            splice_weight: 1.0,
            new_mode_weight: 2.0,
            preference_weight: 1.0,
            restriction_factor: 10,
        }
    }
}

impl MutationRates {
    /// Whether any mutation may add or delete a mode.
    pub fn changes_modes(&self) -> bool {
        self.new_mode_previous > 0.0
            || self.new_mode_random > 0.0
            || self.new_mode_duplicate > 0.0
            || self.delete_mode > 0.0
    }

    /// Probabilities must lie in [0, 1], sigma be finite and >= 0, the cap in
    /// `1..=MAX_MODES`, the weight ranges in `[0, MAX_WEIGHT]`, the restriction's factor in
    /// 1..=1,000,000; errors name the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        for (field, p) in [
            ("weight", self.weight),
            ("weight_link_probability", self.weight_link_probability),
            ("add_link", self.add_link),
            ("splice", self.splice),
            ("new_mode_previous", self.new_mode_previous),
            ("new_mode_random", self.new_mode_random),
            ("new_mode_duplicate", self.new_mode_duplicate),
            ("delete_mode", self.delete_mode),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(FieldError::new(
                    field,
                    format!("{p} is not a probability: allowed [0, 1]"),
                ));
            }
        }
        let s = self.weight_sigma;
        if !s.is_finite() || s < 0.0 {
            return Err(FieldError::new(
                "weight_sigma",
                format!("{s} is not a standard deviation: it must be finite and >= 0"),
            ));
        }
        for (field, w) in [
            ("add_link_weight", self.add_link_weight),
            ("splice_weight", self.splice_weight),
            ("new_mode_weight", self.new_mode_weight),
            ("preference_weight", self.preference_weight),
        ] {
            // A weight's largest size.
            mmevo_systems::check_range(field, w, 0.0, MAX_WEIGHT)?;
        }
        let restriction = self.restriction_factor as i128;
        mmevo_systems::check_int(
            "restriction_factor",
            restriction,
            1,
            MAX_RESTRICTION_FACTOR as i64,
        )?;
        mmevo_systems::check_int("max_modes", self.max_modes as i128, 1, MAX_MODES as i64)?;
        Ok(())
    }
}

/// How a run's genomes start (a run configuration's `network` section): the Feature Selective
/// start with `modes` modes under `arbitration`, with a preference output in every mode when
/// `preference` is true or when several modes are arbitrated by preference.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkConfig {
    /// Modes each genome starts with: 1 for a single mode, 2 for multitask (Fight, Flight).
    pub modes: usize,
    /// `preference` (highest preference output wins), `multitask` (the task picks the mode) or
    /// `softmax(temperature: 0.25)` (probabilistic arbitration).
    pub arbitration: Arbitration,
    /// Give even a single starting mode a preference output.
    pub preference: bool,
}

impl Default for NetworkConfig {
    fn default() -> Self {
        NetworkConfig {
            modes: 1,
            arbitration: Arbitration::Preference,
            preference: false,
        }
    }
}

impl NetworkConfig {
    /// Checks the start against the mutation rates. Errors name the field from the run
    /// configuration's root (`network.modes`, `mutation.max_modes`, ...).
    pub fn validate(&self, rates: &MutationRates) -> Result<(), FieldError> {
        if !(1..=MAX_MODES).contains(&self.modes) {
            return Err(FieldError::new(
                "network.modes",
                format!("{} is out of range: allowed 1 to {MAX_MODES}", self.modes),
            ));
        }
        self.arbitration
            .validate()
            .map_err(|e| FieldError::new(format!("network.arbitration.{}", e.field), e.message))?;
        if self.arbitration == Arbitration::Multitask {
            if self.modes != 2 {
                return Err(FieldError::new(
                    "network.modes",
                    format!(
                        "{}: multitask arbitration needs one mode per task (Fight = 0, Flight = 1), so 2",
                        self.modes
                    ),
                ));
            }
            for (field, rate) in [
                ("new_mode_previous", rates.new_mode_previous),
                ("new_mode_random", rates.new_mode_random),
                ("new_mode_duplicate", rates.new_mode_duplicate),
                ("delete_mode", rates.delete_mode),
            ] {
                if rate > 0.0 {
                    return Err(FieldError::new(
                        format!("mutation.{field}"),
                        "must be 0 with multitask arbitration: the task, not a preference, picks the mode, so modes cannot be added or deleted",
                    ));
                }
            }
        }
        if rates.max_modes < self.modes {
            return Err(FieldError::new(
                "mutation.max_modes",
                format!(
                    "{} is below network.modes ({}): genomes would start above the cap",
                    rates.max_modes, self.modes
                ),
            ));
        }
        Ok(())
    }
}

/// The three ways the new-mode mutation wires a new mode (evolution.md, "Output modes").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NewMode {
    /// MM(P): new output k reads output k of the last existing mode, weight uniform in [-w, w]
    /// (`new_mode_weight`).
    Previous,
    /// MM(R): new output k reads a random non-output node, weight uniform in [-w, w].
    Random,
    /// MM(D): the new outputs copy every enabled incoming link of a random existing mode's
    /// outputs, with the same weights.
    Duplicate,
}

impl NewMode {
    pub const ALL: [NewMode; 3] = [NewMode::Previous, NewMode::Random, NewMode::Duplicate];

    fn rate(self, rates: &MutationRates) -> f64 {
        match self {
            NewMode::Previous => rates.new_mode_previous,
            NewMode::Random => rates.new_mode_random,
            NewMode::Duplicate => rates.new_mode_duplicate,
        }
    }
}

/// Largest restriction factor a configuration may give.
pub const MAX_RESTRICTION_FACTOR: u32 = 1_000_000;

/// The restriction on new-mode mutation: the least-used mode drove at least
/// `1 / (factor * modes)` of the steps (the spec's factor is 10), with `modes = usage.len()`;
/// exactly, in integers: `factor * modes * min(usage) >= sum(usage)`. A genome that drove no
/// step at all (or has no usage) does not pass.
pub fn least_used_share_allows_new_mode(usage: &[u64], factor: u32) -> bool {
    let total: u128 = usage.iter().map(|&u| u as u128).sum();
    let Some(&min) = usage.iter().min() else {
        return false;
    };
    total > 0 && factor as u128 * usage.len() as u128 * min as u128 >= total
}

/// The least-used mode by a genome's usage (ties: the last, the newest of them); `None` for no
/// usage.
pub fn least_used_mode(usage: &[u64]) -> Option<usize> {
    let min = *usage.iter().min()?;
    usage.iter().rposition(|&u| u == min)
}

/// Which mutations changed the genome in one call of [`Genome::mutate`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Mutations {
    /// Number of links whose weight was perturbed (0 when the weight mutation did not fire).
    pub weights: usize,
    /// A link was added.
    pub add_link: bool,
    /// A hidden node was spliced into a link.
    pub splice: bool,
    /// MM(P) added a mode.
    pub new_mode_previous: bool,
    /// MM(R) added a mode.
    pub new_mode_random: bool,
    /// MM(D) added a mode.
    pub new_mode_duplicate: bool,
    /// A new-mode mutation fired but the restriction or the cap (or multitask arbitration)
    /// blocked it.
    pub new_mode_blocked: bool,
    /// The mode deleted (its index before the deletion).
    pub deleted_mode: Option<usize>,
}

impl Mutations {
    /// Whether the weight perturbation fired and changed at least one link.
    pub fn weights_fired(&self) -> bool {
        self.weights > 0
    }
}

fn kind_rank(k: NodeKind) -> u8 {
    match k {
        NodeKind::Input => 0,
        NodeKind::Hidden => 1,
        NodeKind::Output => 2,
    }
}

impl Genome {
    /// The Feature Selective start: inputs (ids `0..n_inputs`), no hidden nodes, and for each of
    /// `modes` modes the outputs turn, thrust and, when the mode needs one, preference. A mode
    /// gets a preference output when `preference` is true or when there is more than one mode
    /// under preference or softmax arbitration (multitask arbitration does not read
    /// preferences). Each
    /// output gets one link from one input chosen uniformly at random, weight uniform in
    /// [-1, 1]. Output ids and innovations come from `innov`.
    ///
    /// Panics if `n_inputs` or `modes` is 0.
    pub fn feature_selective(
        n_inputs: usize,
        modes: usize,
        preference: bool,
        arbitration: Arbitration,
        rng: &mut impl Rng,
        innov: &mut Innovations,
    ) -> Genome {
        assert!(n_inputs > 0, "a genome needs at least one input");
        assert!(modes > 0, "a genome needs at least one mode");
        // Input ids are 0..n_inputs; new ids must come after them.
        innov.next_node = innov.next_node.max(n_inputs as u32);
        let with_preference = preference || (modes > 1 && arbitration.reads_preferences());
        let per_mode = if with_preference { 3 } else { 2 };
        let mut nodes: Vec<NodeGene> = (0..n_inputs)
            .map(|i| NodeGene {
                id: i as u32,
                kind: NodeKind::Input,
            })
            .collect();
        nodes.reserve(modes * per_mode);
        let mut mode_descs = Vec::with_capacity(modes);
        for _ in 0..modes {
            let turn = innov.node();
            let thrust = innov.node();
            let pref = with_preference.then(|| innov.node());
            for id in [Some(turn), Some(thrust), pref].into_iter().flatten() {
                nodes.push(NodeGene {
                    id,
                    kind: NodeKind::Output,
                });
            }
            mode_descs.push(ModeDesc {
                turn,
                thrust,
                preference: pref,
            });
        }
        let links = nodes[n_inputs..]
            .iter()
            .map(|out| {
                let source = rng.random_range(0..n_inputs) as u32;
                let weight = rng.random_range(-1.0f32..=1.0);
                LinkGene {
                    innovation: innov.link(),
                    source,
                    target: out.id,
                    weight,
                    enabled: true,
                }
            })
            .collect();
        Genome {
            nodes,
            links,
            modes: mode_descs,
            arbitration,
        }
    }

    /// Applies the mutations independently, each at its rate, in this order: weight
    /// perturbation, add link, splice, MM(P), MM(R), MM(D), mode deletion. Returns what changed.
    /// `usage` is the genome's mode usage from its evaluation (one count per mode: the steps in
    /// which each mode drove an agent, over all team members and trials); the restriction and
    /// mode deletion read it.
    ///
    /// - Weights: each link (enabled or not), with probability `weight_link_probability`, gets
    ///   `+ N(0, weight_sigma)`, clamped to `[-MAX_WEIGHT, MAX_WEIGHT]`.
    /// - Add link: a new link drawn uniformly among the (source, target) pairs with any source
    ///   and a non-input target that no existing link (enabled or not) joins; this is the same as
    ///   drawing a uniform node and a uniform non-input node until the pair is new. Recurrent
    ///   links, self-links included, are allowed. Weight uniform in [-w, w]
    ///   (`add_link_weight`). No pair: nothing.
    /// - Splice: a uniformly random enabled link is disabled and replaced by a new hidden node
    ///   placed after every hidden node and before the first output, with a link of weight
    ///   `splice_weight` from the old source and a link with the old weight to the old target
    ///   (appended in that order). No enabled link: nothing.
    ///
    /// - New mode, MM(P), MM(R) and MM(D) each at its own rate (see [`Genome::add_mode`]): only
    ///   under preference or softmax arbitration, only while the genome has fewer than
    ///   `max_modes` modes and, with `restrict_new_mode`, only while the least-used mode of the
    ///   evaluation drove at least `1 / (restriction_factor * modes)` of its steps
    ///   ([`least_used_share_allows_new_mode`], on `usage`, so on the modes as evaluated). A
    ///   blocked mutation sets `new_mode_blocked` and changes nothing.
    /// - Mode deletion: the least-used mode of the evaluation ([`least_used_mode`]; ties: the
    ///   newest) is deleted ([`Genome::delete_mode`]) when the evaluated genome had at least two
    ///   modes and arbitration is not multitask. Modes added in the same call are never deleted
    ///   (they have no usage yet).
    ///
    /// Random draws, in order: the weight rate, one per link if it fired, and one normal per
    /// perturbed link; the add-link rate, then one pair index and a weight if it fired and a pair
    /// exists; the splice rate, then one link index if it fired and an enabled link exists; then
    /// for MM(P), MM(R), MM(D) and deletion in turn, the rate (only when it is above 0, so runs
    /// without mode mutations draw exactly as before) and, when it fired and is allowed, the
    /// draws of [`Genome::add_mode`].
    ///
    /// Panics if `rates` fails [`MutationRates::validate`] or `usage` does not have one count
    /// per mode.
    pub fn mutate(
        &mut self,
        rates: &MutationRates,
        usage: &[u64],
        rng: &mut impl Rng,
        innov: &mut Innovations,
    ) -> Mutations {
        if let Err(e) = rates.validate() {
            panic!("invalid mutation rates: {e}");
        }
        assert_eq!(
            usage.len(),
            self.modes.len(),
            "mode usage must have one count per mode"
        );
        let mut fired = Mutations::default();
        if rng.random_bool(rates.weight) {
            fired.weights = self.perturb_weights(rates, rng);
        }
        if rng.random_bool(rates.add_link) {
            fired.add_link = self.add_link(rates.add_link_weight, rng, innov);
        }
        if rng.random_bool(rates.splice) {
            fired.splice = self.splice(rates.splice_weight, rng, innov);
        }
        let share_ok = !rates.restrict_new_mode
            || least_used_share_allows_new_mode(usage, rates.restriction_factor);
        for kind in NewMode::ALL {
            let rate = kind.rate(rates);
            if !(rate > 0.0 && rng.random_bool(rate)) {
                continue;
            }
            let allowed = share_ok
                && self.modes.len() < rates.max_modes
                && self.arbitration.reads_preferences();
            if !allowed {
                fired.new_mode_blocked = true;
                continue;
            }
            self.add_mode(kind, rates, rng, innov);
            match kind {
                NewMode::Previous => fired.new_mode_previous = true,
                NewMode::Random => fired.new_mode_random = true,
                NewMode::Duplicate => fired.new_mode_duplicate = true,
            }
        }
        if rates.delete_mode > 0.0
            && rng.random_bool(rates.delete_mode)
            && usage.len() >= 2
            && self.arbitration.reads_preferences()
        {
            let m = least_used_mode(usage).expect("at least two modes");
            self.delete_mode(m);
            fired.deleted_mode = Some(m);
        }
        fired
    }

    /// The nodes that are not outputs (inputs and hidden nodes): the first ones in node order.
    fn n_non_output(&self) -> usize {
        self.nodes
            .iter()
            .position(|n| n.kind == NodeKind::Output)
            .unwrap_or(self.nodes.len())
    }

    /// A new output node at the end of the node order.
    fn push_output(&mut self, innov: &mut Innovations) -> u32 {
        let id = innov.node();
        self.nodes.push(NodeGene {
            id,
            kind: NodeKind::Output,
        });
        id
    }

    fn push_link(&mut self, innov: &mut Innovations, source: u32, target: u32, weight: f32) {
        self.links.push(LinkGene {
            innovation: innov.link(),
            source,
            target,
            weight,
            enabled: true,
        });
    }

    /// A link into `target` from a uniformly random non-output node (input or hidden), weight
    /// uniform in `[-range, range]`. Draws the node, then the weight.
    fn link_from_random_non_output(
        &mut self,
        target: u32,
        range: f32,
        rng: &mut impl Rng,
        innov: &mut Innovations,
    ) {
        let n = self.n_non_output();
        let source = self.nodes[rng.random_range(0..n)].id;
        let weight = rng.random_range(-range..=range);
        self.push_link(innov, source, target, weight);
    }

    /// Adds one mode (evolution.md, "Output modes"): three new output nodes, turn, thrust and
    /// preference, appended in that order at the end of the node order, wired by `kind`:
    ///
    /// - [`NewMode::Previous`]: the new turn gets one link from the last mode's turn, the new
    ///   thrust one from the last mode's thrust, each weight uniform in [-w, w]
    ///   (`new_mode_weight`);
    /// - [`NewMode::Random`]: each new output (turn, then thrust) gets one link from a uniformly
    ///   random non-output node, weight uniform in [-w, w];
    /// - [`NewMode::Duplicate`]: a uniformly random existing mode is copied: every enabled link
    ///   into its turn (thrust), in genome order, is copied into the new turn (thrust) with the
    ///   same weight. A copied link whose source is the copied mode's own turn or thrust reads
    ///   the new mode's turn or thrust instead, so the copy's self- and cross-links (its memory)
    ///   are its own, like the original's.
    ///
    /// Then the new preference output gets one link from a uniformly random non-output node,
    /// weight uniform in [-w, w] (`preference_weight`).
    ///
    /// A mode without a preference output (a single-mode genome started without one) cannot
    /// take part in preference or softmax arbitration among several modes, so first every such
    /// mode gets one: a new output node, appended before the new mode's, wired like the new
    /// preference output (one link from a random non-output node, weight in [-1, 1]).
    ///
    /// Innovations and node ids come from `innov` in the order the genes are created. Random
    /// draws, in order: per retrofitted preference, its source and weight; MM(P): two weights;
    /// MM(R): turn's source and weight, thrust's source and weight; MM(D): the mode index; then
    /// the preference's source and weight. The arbitration is left as it is (the caller checks
    /// that it reads preferences).
    pub fn add_mode(
        &mut self,
        kind: NewMode,
        rates: &MutationRates,
        rng: &mut impl Rng,
        innov: &mut Innovations,
    ) {
        let (policy, preference_range) = (rates.new_mode_weight, rates.preference_weight);
        for m in 0..self.modes.len() {
            if self.modes[m].preference.is_none() {
                let p = self.push_output(innov);
                self.modes[m].preference = Some(p);
                self.link_from_random_non_output(p, preference_range, rng, innov);
            }
        }
        let last = self.modes.last().expect("a genome has a mode").clone();
        let turn = self.push_output(innov);
        let thrust = self.push_output(innov);
        let preference = self.push_output(innov);
        match kind {
            NewMode::Previous => {
                for (from, to) in [(last.turn, turn), (last.thrust, thrust)] {
                    let weight = rng.random_range(-policy..=policy);
                    self.push_link(innov, from, to, weight);
                }
            }
            NewMode::Random => {
                self.link_from_random_non_output(turn, policy, rng, innov);
                self.link_from_random_non_output(thrust, policy, rng, innov);
            }
            NewMode::Duplicate => {
                let copied = self.modes[rng.random_range(0..self.modes.len())].clone();
                let own = |id: u32| {
                    if id == copied.turn {
                        turn
                    } else if id == copied.thrust {
                        thrust
                    } else {
                        id
                    }
                };
                for (from, to) in [(copied.turn, turn), (copied.thrust, thrust)] {
                    let incoming: Vec<(u32, f32)> = self
                        .links
                        .iter()
                        .filter(|l| l.enabled && l.target == from)
                        .map(|l| (own(l.source), l.weight))
                        .collect();
                    for (source, weight) in incoming {
                        self.push_link(innov, source, to, weight);
                    }
                }
            }
        }
        self.link_from_random_non_output(preference, preference_range, rng, innov);
        self.modes.push(ModeDesc {
            turn,
            thrust,
            preference: Some(preference),
        });
    }

    /// Deletes mode `m`: the mode, its output nodes (those no remaining mode also uses) and
    /// every link into them. Links out of them go too, since their source no longer exists.
    /// Nothing else changes, so the genome stays valid. Panics if `m` is out of range or the
    /// genome has a single mode.
    pub fn delete_mode(&mut self, m: usize) {
        assert!(self.modes.len() > 1, "the last mode cannot be deleted");
        let gone = self.modes.remove(m);
        let still_used: HashSet<u32> = self
            .modes
            .iter()
            .flat_map(|md| [Some(md.turn), Some(md.thrust), md.preference])
            .flatten()
            .collect();
        let removed: HashSet<u32> = [Some(gone.turn), Some(gone.thrust), gone.preference]
            .into_iter()
            .flatten()
            .filter(|id| !still_used.contains(id))
            .collect();
        self.nodes.retain(|n| !removed.contains(&n.id));
        self.links
            .retain(|l| !removed.contains(&l.target) && !removed.contains(&l.source));
    }

    fn perturb_weights(&mut self, rates: &MutationRates, rng: &mut impl Rng) -> usize {
        let normal = Normal::new(0.0f64, rates.weight_sigma).expect("sigma validated as finite");
        let mut changed = 0;
        for l in &mut self.links {
            if rng.random_bool(rates.weight_link_probability) {
                let w = l.weight as f64 + normal.sample(rng);
                l.weight = (w as f32).clamp(-MAX_WEIGHT, MAX_WEIGHT);
                changed += 1;
            }
        }
        changed
    }

    fn add_link(&mut self, range: f32, rng: &mut impl Rng, innov: &mut Innovations) -> bool {
        // Non-input node positions, for the targets.
        let targets: Vec<u32> = self
            .nodes
            .iter()
            .filter(|n| n.kind != NodeKind::Input)
            .map(|n| n.id)
            .collect();
        let target_set: HashSet<u32> = targets.iter().copied().collect();
        let existing: HashSet<(u32, u32)> = self
            .links
            .iter()
            .filter(|l| target_set.contains(&l.target))
            .map(|l| (l.source, l.target))
            .collect();
        let mut out_degree: HashMap<u32, usize> = HashMap::new();
        for &(s, _) in &existing {
            *out_degree.entry(s).or_default() += 1;
        }
        let free = |id: u32| targets.len() - out_degree.get(&id).copied().unwrap_or(0);
        let total: usize = self.nodes.iter().map(|n| free(n.id)).sum();
        if total == 0 {
            return false;
        }
        let mut k = rng.random_range(0..total);
        let source = self
            .nodes
            .iter()
            .find(|n| {
                let f = free(n.id);
                if k < f {
                    true
                } else {
                    k -= f;
                    false
                }
            })
            .expect("k < total")
            .id;
        let target = targets
            .iter()
            .copied()
            .filter(|&t| !existing.contains(&(source, t)))
            .nth(k)
            .expect("k < free(source)");
        let weight = rng.random_range(-range..=range);
        self.links.push(LinkGene {
            innovation: innov.link(),
            source,
            target,
            weight,
            enabled: true,
        });
        true
    }

    fn splice(&mut self, weight_in: f32, rng: &mut impl Rng, innov: &mut Innovations) -> bool {
        let enabled = self.n_enabled_links();
        if enabled == 0 {
            return false;
        }
        let k = rng.random_range(0..enabled);
        let old = self
            .links
            .iter_mut()
            .filter(|l| l.enabled)
            .nth(k)
            .expect("k < enabled");
        old.enabled = false;
        let (source, target, weight) = (old.source, old.target, old.weight);
        let id = innov.node();
        let at = self
            .nodes
            .iter()
            .position(|n| n.kind == NodeKind::Output)
            .unwrap_or(self.nodes.len());
        self.nodes.insert(
            at,
            NodeGene {
                id,
                kind: NodeKind::Hidden,
            },
        );
        self.links.push(LinkGene {
            innovation: innov.link(),
            source,
            target: id,
            weight: weight_in,
            enabled: true,
        });
        self.links.push(LinkGene {
            innovation: innov.link(),
            source: id,
            target,
            weight,
            enabled: true,
        });
        true
    }

    /// The network description the world compiles: nodes in order, enabled links only, in
    /// genome order.
    pub fn to_desc(&self) -> NetworkDesc {
        NetworkDesc {
            nodes: self
                .nodes
                .iter()
                .map(|n| NodeDesc {
                    id: n.id,
                    kind: n.kind,
                })
                .collect(),
            links: self
                .links
                .iter()
                .filter(|l| l.enabled)
                .map(|l| LinkDesc {
                    source: l.source,
                    target: l.target,
                    weight: l.weight,
                })
                .collect(),
            modes: self.modes.clone(),
            arbitration: self.arbitration,
        }
    }

    /// Checks a genome (e.g. one loaded from a file) against a task's input count, naming the
    /// field on error: sizes within `MAX_NODES` / `MAX_LINKS`, node ids unique, nodes ordered
    /// inputs, hidden, outputs, exactly `n_inputs` inputs, links between existing nodes and not
    /// into an input, weights finite with `|w| <= MAX_WEIGHT`, innovations unique, no two links
    /// joining the same (source, target), modes naming output nodes, and that
    /// `to_desc().compile(n_inputs)` succeeds.
    pub fn validate(&self, n_inputs: usize) -> Result<(), FieldError> {
        mmevo_systems::check_sizes(self.nodes.len(), self.links.len())?;
        let mut index: HashMap<u32, usize> = HashMap::with_capacity(self.nodes.len());
        let mut prev_rank = 0;
        for (i, n) in self.nodes.iter().enumerate() {
            if index.insert(n.id, i).is_some() {
                return Err(FieldError::new(
                    format!("nodes[{i}].id"),
                    format!("duplicate node id {}", n.id),
                ));
            }
            let rank = kind_rank(n.kind);
            if rank < prev_rank {
                return Err(FieldError::new(
                    format!("nodes[{i}].kind"),
                    "nodes must be ordered: inputs, then hidden nodes, then outputs",
                ));
            }
            prev_rank = rank;
        }
        let inputs = self
            .nodes
            .iter()
            .take_while(|n| n.kind == NodeKind::Input)
            .count();
        if inputs != n_inputs {
            return Err(FieldError::new(
                "nodes",
                format!("the genome has {inputs} input nodes but the task provides {n_inputs}"),
            ));
        }
        // Which sensor an input reads is its place in the list, and links name nodes by id: an
        // input whose id is not its place would make the links read another sensor.
        if let Some((i, n)) = self.nodes[..inputs]
            .iter()
            .enumerate()
            .find(|(i, n)| n.id as usize != *i)
        {
            return Err(FieldError::new(
                format!("nodes[{i}].id"),
                format!(
                    "input {i} has id {}; the inputs are ids 0 to {} in order (input i reads \
                     sensor i)",
                    n.id,
                    inputs - 1
                ),
            ));
        }
        let mut innovations: HashMap<u64, usize> = HashMap::with_capacity(self.links.len());
        let mut pairs: HashMap<(u32, u32), usize> = HashMap::with_capacity(self.links.len());
        for (i, l) in self.links.iter().enumerate() {
            if !index.contains_key(&l.source) {
                return Err(FieldError::new(
                    format!("links[{i}].source"),
                    format!("no node has id {}", l.source),
                ));
            }
            match index.get(&l.target) {
                None => {
                    return Err(FieldError::new(
                        format!("links[{i}].target"),
                        format!("no node has id {}", l.target),
                    ));
                }
                Some(&t) if self.nodes[t].kind == NodeKind::Input => {
                    return Err(FieldError::new(
                        format!("links[{i}].target"),
                        format!(
                            "node {} is an input; links cannot lead into inputs",
                            l.target
                        ),
                    ));
                }
                Some(_) => {}
            }
            if !l.weight.is_finite() || l.weight.abs() > MAX_WEIGHT {
                return Err(FieldError::new(
                    format!("links[{i}].weight"),
                    format!(
                        "{} is not a finite weight within [-{MAX_WEIGHT}, {MAX_WEIGHT}]",
                        mmevo_systems::shown_f32(l.weight)
                    ),
                ));
            }
            if let Some(j) = innovations.insert(l.innovation, i) {
                return Err(FieldError::new(
                    format!("links[{i}].innovation"),
                    format!("innovation {} is also links[{j}]'s", l.innovation),
                ));
            }
            if let Some(j) = pairs.insert((l.source, l.target), i) {
                return Err(FieldError::new(
                    format!("links[{i}]"),
                    format!(
                        "links[{j}] already joins node {} to node {}",
                        l.source, l.target
                    ),
                ));
            }
        }
        for (m, md) in self.modes.iter().enumerate() {
            for (name, id) in [("turn", Some(md.turn)), ("thrust", Some(md.thrust))]
                .into_iter()
                .chain([("preference", md.preference)])
            {
                let Some(id) = id else { continue };
                let field = format!("modes[{m}].{name}");
                match index.get(&id) {
                    None => return Err(FieldError::new(field, format!("no node has id {id}"))),
                    Some(&i) if self.nodes[i].kind != NodeKind::Output => {
                        return Err(FieldError::new(
                            field,
                            format!("node {id} is not an output node"),
                        ));
                    }
                    Some(_) => {}
                }
            }
        }
        // Each mode has outputs of its own (evolution.md: a new mode adds two policy outputs and
        // one preference output); no output node serves two roles.
        let mut role: HashMap<u32, String> = HashMap::new();
        for (m, md) in self.modes.iter().enumerate() {
            let roles = [
                ("turn", Some(md.turn)),
                ("thrust", Some(md.thrust)),
                ("preference", md.preference),
            ];
            for (name, id) in roles {
                let Some(id) = id else { continue };
                let field = format!("modes[{m}].{name}");
                if let Some(other) = role.insert(id, field.clone()) {
                    return Err(FieldError::new(
                        field,
                        format!(
                            "output node {id} is already `{other}`: each mode has output nodes of its own"
                        ),
                    ));
                }
            }
        }
        if self.arbitration == mmevo_systems::Arbitration::Multitask && self.modes.len() != 2 {
            return Err(FieldError::new(
                "modes",
                format!(
                    "{} modes under multitask arbitration: it has one mode per task (Fight = 0, Flight = 1), so exactly 2",
                    self.modes.len()
                ),
            ));
        }
        self.to_desc().compile(n_inputs).map(|_| ())
    }

    pub fn n_hidden(&self) -> usize {
        self.nodes
            .iter()
            .filter(|n| n.kind == NodeKind::Hidden)
            .count()
    }

    pub fn n_enabled_links(&self) -> usize {
        self.links.iter().filter(|l| l.enabled).count()
    }

    /// Whether `link` is recurrent: its target does not come after its source in node order
    /// (self-links included). A link naming a node the genome lacks is not recurrent.
    pub fn is_recurrent(&self, link: &LinkGene) -> bool {
        let pos = |id: u32| self.nodes.iter().position(|n| n.id == id);
        match (pos(link.source), pos(link.target)) {
            (Some(s), Some(t)) => t <= s,
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmevo_systems::MAX_NODES;
    use mmevo_systems::math::tanh;
    use rand::SeedableRng;
    use rand_pcg::Pcg64Mcg;

    fn rng(seed: u64) -> Pcg64Mcg {
        Pcg64Mcg::seed_from_u64(seed)
    }

    /// Some usage for every mode, as if each drove agents in 100 steps.
    fn used(g: &Genome) -> Vec<u64> {
        vec![100; g.modes.len()]
    }

    fn only(weight: f64, add_link: f64, splice: f64) -> MutationRates {
        MutationRates {
            weight,
            add_link,
            splice,
            ..MutationRates::default()
        }
    }

    /// A genome with every input linked to every output: many links, one mode.
    fn dense(n_inputs: usize) -> (Genome, Innovations) {
        let mut innov = Innovations::new(n_inputs);
        let mut g = Genome::feature_selective(
            n_inputs,
            1,
            false,
            Arbitration::Preference,
            &mut rng(1),
            &mut innov,
        );
        g.links.clear();
        let outs: Vec<u32> = g.modes.iter().flat_map(|m| [m.turn, m.thrust]).collect();
        for s in 0..n_inputs as u32 {
            for &t in &outs {
                g.links.push(LinkGene {
                    innovation: innov.link(),
                    source: s,
                    target: t,
                    weight: 0.25,
                    enabled: true,
                });
            }
        }
        (g, innov)
    }

    fn check_order(g: &Genome, n_inputs: usize) {
        let ranks: Vec<u8> = g.nodes.iter().map(|n| kind_rank(n.kind)).collect();
        assert!(ranks.windows(2).all(|w| w[0] <= w[1]), "{ranks:?}");
        assert!(
            g.nodes[..n_inputs]
                .iter()
                .all(|n| n.kind == NodeKind::Input)
        );
    }

    #[test]
    fn feature_selective_start_has_one_input_link_per_output_and_no_hidden_nodes() {
        for (modes, preference, arb, outputs) in [
            (1, false, Arbitration::Preference, 2),
            (1, true, Arbitration::Preference, 3),
            (2, false, Arbitration::Preference, 6),
            (3, false, Arbitration::Preference, 9),
            (2, false, Arbitration::Multitask, 4),
            (2, true, Arbitration::Multitask, 6),
        ] {
            let mut innov = Innovations::new(38);
            let g = Genome::feature_selective(38, modes, preference, arb, &mut rng(7), &mut innov);
            g.validate(38).unwrap();
            assert_eq!(g.n_hidden(), 0);
            assert_eq!(g.nodes.len(), 38 + outputs);
            assert_eq!(g.modes.len(), modes);
            assert_eq!(g.arbitration, arb);
            for (i, n) in g.nodes[..38].iter().enumerate() {
                assert_eq!(n.id, i as u32);
                assert_eq!(n.kind, NodeKind::Input);
            }
            assert!(g.nodes[38..].iter().all(|n| n.kind == NodeKind::Output));
            assert_eq!(g.links.len(), outputs);
            for out in &g.nodes[38..] {
                let incoming: Vec<&LinkGene> =
                    g.links.iter().filter(|l| l.target == out.id).collect();
                assert_eq!(incoming.len(), 1);
                let l = incoming[0];
                assert!(l.enabled);
                assert!(l.source < 38);
                assert!((-1.0..=1.0).contains(&l.weight));
            }
            assert_eq!(innov.next_node, (38 + outputs) as u32);
            assert_eq!(innov.next_link, outputs as u64);
            let innovs: HashSet<u64> = g.links.iter().map(|l| l.innovation).collect();
            assert_eq!(innovs.len(), outputs);
            assert!(
                g.modes
                    .iter()
                    .all(|m| m.preference.is_some() == (outputs % 3 == 0))
            );
        }
        // Sources are spread over the inputs, weights over [-1, 1].
        let mut innov = Innovations::new(38);
        let mut r = rng(3);
        let mut sources = HashSet::new();
        let (mut lo, mut hi) = (0.0f32, 0.0f32);
        for _ in 0..200 {
            let g = Genome::feature_selective(
                38,
                1,
                false,
                Arbitration::Preference,
                &mut r,
                &mut innov,
            );
            for l in &g.links {
                sources.insert(l.source);
                lo = lo.min(l.weight);
                hi = hi.max(l.weight);
            }
        }
        assert_eq!(sources.len(), 38);
        assert!(lo < -0.95 && hi > 0.95);
    }

    #[test]
    fn add_link_never_duplicates_a_link() {
        // 2 inputs, 2 outputs: 4 sources x 2 targets = 8 pairs, 2 taken at the start.
        let mut innov = Innovations::new(2);
        let mut r = rng(11);
        let mut g =
            Genome::feature_selective(2, 1, false, Arbitration::Preference, &mut r, &mut innov);
        // A disabled link still counts as existing.
        g.links[0].enabled = false;
        let rates = only(0.0, 1.0, 0.0);
        for added in 0..6 {
            let m = g.mutate(&rates, &used(&g), &mut r, &mut innov);
            assert!(m.add_link, "pair {added} should have been possible");
            g.validate(2).unwrap();
        }
        let pairs: HashSet<(u32, u32)> = g.links.iter().map(|l| (l.source, l.target)).collect();
        assert_eq!(pairs.len(), 8);
        assert_eq!(g.links.len(), 8);
        let before = g.clone();
        let m = g.mutate(&rates, &used(&g), &mut r, &mut innov);
        assert!(!m.add_link);
        assert_eq!(g, before);

        // In a larger genome, many additions never repeat a pair.
        let mut innov = Innovations::new(5);
        let mut g =
            Genome::feature_selective(5, 2, false, Arbitration::Preference, &mut r, &mut innov);
        for _ in 0..200 {
            g.mutate(&only(0.0, 1.0, 0.3), &used(&g), &mut r, &mut innov);
            let pairs: HashSet<(u32, u32)> = g.links.iter().map(|l| (l.source, l.target)).collect();
            assert_eq!(pairs.len(), g.links.len());
            g.validate(5).unwrap();
        }
    }

    #[test]
    fn add_link_can_make_recurrent_links() {
        let mut innov = Innovations::new(3);
        let mut r = rng(5);
        let mut g =
            Genome::feature_selective(3, 1, false, Arbitration::Preference, &mut r, &mut innov);
        g.mutate(&only(0.0, 0.0, 1.0), &used(&g), &mut r, &mut innov);
        let (mut recurrent, mut self_links) = (0, 0);
        for _ in 0..15 {
            if !g
                .mutate(&only(0.0, 1.0, 0.0), &used(&g), &mut r, &mut innov)
                .add_link
            {
                break;
            }
            let l = g.links.last().unwrap();
            if g.is_recurrent(l) {
                recurrent += 1;
            }
            if l.source == l.target {
                self_links += 1;
            }
        }
        assert!(recurrent > 0);
        assert!(self_links > 0);
        g.validate(3).unwrap();
        // Recurrent links compile and give memory: the network still activates.
        let net = g.to_desc().compile(3).unwrap();
        let mut s = vec![0.0; net.n_nodes()];
        net.activate(&mut s, &[0.5, -0.5, 1.0]);
        assert!(s.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn splice_keeps_the_signal_path() {
        let mut innov = Innovations::new(1);
        let mut r = rng(2);
        let mut g =
            Genome::feature_selective(1, 1, false, Arbitration::Preference, &mut r, &mut innov);
        let before = g.clone();
        let m = g.mutate(&only(0.0, 0.0, 1.0), &used(&g), &mut r, &mut innov);
        assert!(m.splice && !m.add_link && m.weights == 0);
        g.validate(1).unwrap();
        assert_eq!(g.n_hidden(), 1);
        assert_eq!(g.links.len(), 4);
        let old = g.links.iter().position(|l| !l.enabled).unwrap();
        let (s, t, w) = (
            g.links[old].source,
            g.links[old].target,
            g.links[old].weight,
        );
        assert_eq!(before.links[old].source, s);
        assert_eq!(before.links[old].weight, w);
        let hidden = g.nodes[1].id;
        assert_eq!(g.nodes[1].kind, NodeKind::Hidden);
        let inc = &g.links[2];
        let out = &g.links[3];
        assert_eq!((inc.source, inc.target, inc.weight), (s, hidden, 1.0));
        assert_eq!((out.source, out.target, out.weight), (hidden, t, w));
        assert!(inc.enabled && out.enabled);
        assert!(!g.is_recurrent(inc) && !g.is_recurrent(out));
        assert_ne!(inc.innovation, out.innovation);

        let net = g.to_desc().compile(1).unwrap();
        let t_pos = g.nodes.iter().position(|n| n.id == t).unwrap();
        let other = g
            .links
            .iter()
            .find(|l| l.enabled && l.target != t && l.target != hidden);
        for x in [-2.0f32, -0.3, 0.0, 0.7, 3.0] {
            let mut state = vec![0.0; net.n_nodes()];
            net.activate(&mut state, &[x]);
            let expected = tanh(w * tanh(1.0 * x));
            assert!((state[t_pos] - expected).abs() < 1e-6, "{x}");
            // The untouched output still reads the input directly.
            if let Some(l) = other {
                let p = g.nodes.iter().position(|n| n.id == l.target).unwrap();
                assert!((state[p] - tanh(l.weight * x)).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn splice_places_the_new_node_after_hidden_before_outputs() {
        let mut innov = Innovations::new(4);
        let mut r = rng(9);
        let mut g =
            Genome::feature_selective(4, 2, false, Arbitration::Preference, &mut r, &mut innov);
        let outputs: Vec<u32> = g.nodes[4..].iter().map(|n| n.id).collect();
        let mut created = Vec::new();
        for _ in 0..30 {
            let id = innov.next_node;
            let m = g.mutate(&only(0.0, 0.5, 1.0), &used(&g), &mut r, &mut innov);
            assert!(m.splice);
            created.push(id);
            check_order(&g, 4);
            let hidden: Vec<u32> = g
                .nodes
                .iter()
                .filter(|n| n.kind == NodeKind::Hidden)
                .map(|n| n.id)
                .collect();
            assert_eq!(hidden, created);
            assert_eq!(g.nodes[4 + created.len() - 1].id, id);
            let outs: Vec<u32> = g.nodes[4 + created.len()..].iter().map(|n| n.id).collect();
            assert_eq!(outs, outputs);
            g.validate(4).unwrap();
        }
    }

    #[test]
    fn weight_perturbation_changes_about_half_the_links_with_sigma_half() {
        let (base, mut innov) = dense(10);
        let n = base.links.len();
        let mut r = rng(21);
        let rates = only(1.0, 0.0, 0.0);
        let (mut changed, mut total) = (0usize, 0usize);
        let mut deltas = Vec::new();
        for _ in 0..200 {
            let mut g = base.clone();
            let m = g.mutate(&rates, &used(&g), &mut r, &mut innov);
            let mut c = 0;
            for (a, b) in base.links.iter().zip(&g.links) {
                if a.weight != b.weight {
                    c += 1;
                    deltas.push((b.weight - a.weight) as f64);
                }
            }
            assert_eq!(m.weights, c);
            changed += c;
            total += n;
            // Only weights change.
            assert_eq!(g.nodes, base.nodes);
            assert_eq!(g.links.len(), n);
        }
        let frac = changed as f64 / total as f64;
        assert!((0.45..0.55).contains(&frac), "{frac}");
        let mean = deltas.iter().sum::<f64>() / deltas.len() as f64;
        let sd = (deltas.iter().map(|d| (d - mean).powi(2)).sum::<f64>()
            / (deltas.len() - 1) as f64)
            .sqrt();
        assert!(mean.abs() < 0.05, "{mean}");
        assert!((0.45..0.55).contains(&sd), "{sd}");
    }

    #[test]
    fn mutation_rates_fire_at_their_rates() {
        let (base, mut innov) = dense(6);
        let mut r = rng(33);
        let rates = MutationRates::default();
        let trials = 4000;
        let (mut w, mut a, mut s) = (0, 0, 0);
        for _ in 0..trials {
            let mut g = base.clone();
            let m = g.mutate(&rates, &used(&g), &mut r, &mut innov);
            w += m.weights_fired() as usize;
            a += m.add_link as usize;
            s += m.splice as usize;
            assert_eq!(
                g.links.len(),
                base.links.len() + m.add_link as usize + 2 * m.splice as usize
            );
            assert_eq!(g.n_hidden(), m.splice as usize);
        }
        let f = |k: usize| k as f64 / trials as f64;
        // With 12 links, P(weights changed) = 0.9 * (1 - 0.5^12).
        assert!((f(w) - 0.9).abs() < 0.03, "{}", f(w));
        assert!((f(a) - 0.6).abs() < 0.04, "{}", f(a));
        assert!((f(s) - 0.3).abs() < 0.04, "{}", f(s));
        // Rates 0 never fire, rates 1 always do.
        let mut g = base.clone();
        for _ in 0..50 {
            let before = g.clone();
            assert_eq!(
                g.mutate(&only(0.0, 0.0, 0.0), &used(&g), &mut r, &mut innov),
                Mutations::default()
            );
            assert_eq!(g, before);
        }
        for _ in 0..20 {
            let rates = MutationRates {
                weight_link_probability: 1.0,
                ..only(1.0, 1.0, 1.0)
            };
            let m = g.mutate(&rates, &used(&g), &mut r, &mut innov);
            assert!(m.add_link && m.splice);
            assert_eq!(m.weights, g.links.len() - 3);
        }
    }

    #[test]
    fn recurrent_rule_target_not_after_source() {
        // inputs 0,1; hidden 10, 11; outputs 2, 3
        let node = |id, kind| NodeGene { id, kind };
        let link = |innovation, source, target| LinkGene {
            innovation,
            source,
            target,
            weight: 0.5,
            enabled: true,
        };
        let g = Genome {
            nodes: vec![
                node(0, NodeKind::Input),
                node(1, NodeKind::Input),
                node(10, NodeKind::Hidden),
                node(11, NodeKind::Hidden),
                node(2, NodeKind::Output),
                node(3, NodeKind::Output),
            ],
            links: vec![
                link(0, 0, 10),  // forward
                link(1, 10, 11), // forward between hidden nodes
                link(2, 11, 10), // back
                link(3, 10, 10), // self
                link(4, 2, 11),  // output back to hidden
                link(5, 2, 3),   // forward between outputs
                link(6, 3, 2),   // back between outputs
                link(7, 3, 3),   // self on an output
                link(8, 1, 3),   // input to output
            ],
            modes: vec![ModeDesc {
                turn: 2,
                thrust: 3,
                preference: None,
            }],
            arbitration: Arbitration::Preference,
        };
        g.validate(2).unwrap();
        let rec: Vec<bool> = g.links.iter().map(|l| g.is_recurrent(l)).collect();
        assert_eq!(
            rec,
            [false, false, true, true, true, false, true, true, false]
        );
        // A recurrent link reads the previous step: 3 -> 2 carries 3's old value.
        let net = g.to_desc().compile(2).unwrap();
        let mut s = vec![0.0; 6];
        net.activate(&mut s, &[0.0, 1.0]);
        assert_eq!(s[4], 0.0); // node 2: inputs are 0 or last step's zeros
        let node3 = s[5];
        net.activate(&mut s, &[0.0, 1.0]);
        assert_eq!(s[4], tanh(0.5 * node3));
    }

    #[test]
    fn genome_round_trips_through_ron() {
        let mut innov = Innovations::new(38);
        let mut r = rng(4);
        let mut g =
            Genome::feature_selective(38, 2, false, Arbitration::Preference, &mut r, &mut innov);
        for _ in 0..30 {
            g.mutate(&MutationRates::default(), &used(&g), &mut r, &mut innov);
        }
        assert!(g.links.iter().any(|l| !l.enabled));
        let text = ron::to_string(&g).unwrap();
        let back: Genome = ron::from_str(&text).unwrap();
        assert_eq!(back, g);
        let text = ron::to_string(&innov).unwrap();
        assert_eq!(ron::from_str::<Innovations>(&text).unwrap(), innov);
        // Arbitration defaults; unknown fields are rejected.
        let small = "(nodes: [(id: 0, kind: input), (id: 1, kind: output), (id: 2, kind: output)], \
                     links: [(innovation: 0, source: 0, target: 1, weight: 0.5, enabled: true)], \
                     modes: [(turn: 1, thrust: 2)])";
        let s: Genome = ron::from_str(small).unwrap();
        assert_eq!(s.arbitration, Arbitration::Preference);
        s.validate(1).unwrap();
        assert!(
            ron::from_str::<Genome>(&small.replace("enabled: true", "enabled: true, x: 1"))
                .is_err()
        );
        // Mutation rates: defaults for missing fields, unknown fields rejected.
        let m: MutationRates = ron::from_str("(splice: 0.1)").unwrap();
        assert_eq!(
            m,
            MutationRates {
                splice: 0.1,
                ..MutationRates::default()
            }
        );
        assert!(ron::from_str::<MutationRates>("(splcie: 0.1)").is_err());
        let rt = ron::to_string(&m).unwrap();
        assert_eq!(ron::from_str::<MutationRates>(&rt).unwrap(), m);
    }

    #[test]
    fn mutation_rates_validate_names_the_field() {
        MutationRates::default().validate().unwrap();
        let bad = |f: fn(&mut MutationRates)| {
            let mut m = MutationRates::default();
            f(&mut m);
            m.validate().unwrap_err().field
        };
        assert_eq!(bad(|m| m.weight = 1.5), "weight");
        assert_eq!(
            bad(|m| m.weight_link_probability = -0.1),
            "weight_link_probability"
        );
        assert_eq!(bad(|m| m.add_link = f64::NAN), "add_link");
        assert_eq!(bad(|m| m.splice = 2.0), "splice");
        assert_eq!(bad(|m| m.weight_sigma = -1.0), "weight_sigma");
        assert_eq!(bad(|m| m.weight_sigma = f64::INFINITY), "weight_sigma");
        assert_eq!(bad(|m| m.add_link_weight = -1.0), "add_link_weight");
        assert_eq!(bad(|m| m.splice_weight = f32::NAN), "splice_weight");
        assert_eq!(
            bad(|m| m.new_mode_weight = f32::INFINITY),
            "new_mode_weight"
        );
        assert_eq!(
            bad(|m| m.preference_weight = MAX_WEIGHT * 2.0),
            "preference_weight"
        );
        assert_eq!(bad(|m| m.restriction_factor = 0), "restriction_factor");
        assert_eq!(
            bad(|m| m.restriction_factor = MAX_RESTRICTION_FACTOR + 1),
            "restriction_factor"
        );
    }

    #[test]
    fn the_spec_numbers_of_the_mutations_are_the_defaults_and_configurable() {
        // evolution.md: add-link weights in [-1, 1]; a spliced node's link in has weight 1;
        // MM(P) and MM(R) weights in [-2, 2]; preference links in [-1, 1]; the restriction's
        // 1 / (10 * modes).
        let d = MutationRates::default();
        assert_eq!(
            (d.add_link_weight, d.splice_weight, d.new_mode_weight),
            (1.0, 1.0, 2.0)
        );
        assert_eq!((d.preference_weight, d.restriction_factor), (1.0, 10));
        let rates = MutationRates {
            add_link_weight: 0.25,
            splice_weight: 3.0,
            new_mode_weight: 0.5,
            preference_weight: 0.0,
            ..only(0.0, 1.0, 1.0)
        };
        let mut innov = Innovations::new(6);
        let mut r = rng(11);
        let mut g =
            Genome::feature_selective(6, 1, true, Arbitration::Preference, &mut r, &mut innov);
        for _ in 0..20 {
            let before = g.links.len();
            let fired = g.mutate(&rates, &used(&g), &mut r, &mut innov);
            let new = &g.links[before..];
            if fired.add_link {
                assert!(new[0].weight.abs() <= 0.25, "{:?}", new[0]);
            }
            if fired.splice {
                let into = &new[new.len() - 2];
                assert_eq!(into.weight, 3.0);
            }
        }
        for kind in NewMode::ALL {
            let before = g.clone();
            g.add_mode(kind, &rates, &mut r, &mut innov);
            let (_, links) = added(&before, &g);
            let pref = g.modes.last().unwrap().preference.unwrap();
            for l in &links {
                if l.target == pref {
                    assert_eq!(l.weight, 0.0);
                } else if kind != NewMode::Duplicate {
                    assert!(l.weight.abs() <= 0.5, "{kind:?} {l:?}");
                }
            }
        }
        // The restriction's factor: 5 of 105 steps is 1/21, below 1/20 (10 x 2 modes) but above
        // 1/40 (20 x 2).
        assert!(!least_used_share_allows_new_mode(&[100, 5], 10));
        assert!(least_used_share_allows_new_mode(&[100, 5], 20));
    }

    #[test]
    fn validate_rejects_dangling_links_duplicate_ids_nan_weights_and_other_faults() {
        let mut innov = Innovations::new(3);
        let mut r = rng(8);
        let mut good =
            Genome::feature_selective(3, 2, false, Arbitration::Preference, &mut r, &mut innov);
        for _ in 0..5 {
            good.mutate(&only(0.5, 1.0, 1.0), &used(&good), &mut r, &mut innov);
        }
        good.validate(3).unwrap();
        // 3 inputs, 5 hidden nodes, 6 outputs; 6 + 5 + 10 links.
        let field = |f: &dyn Fn(&mut Genome)| {
            let mut g = good.clone();
            f(&mut g);
            g.validate(3).unwrap_err().field
        };
        let hidden = good.nodes[3].id;
        assert_eq!(field(&|g| g.links[1].source = 9999), "links[1].source");
        assert_eq!(field(&|g| g.links[2].target = 9999), "links[2].target");
        assert_eq!(field(&|g| g.nodes[4].id = hidden), "nodes[4].id");
        assert_eq!(field(&|g| g.links[0].weight = f32::NAN), "links[0].weight");
        assert_eq!(
            field(&|g| g.links[3].weight = f32::INFINITY),
            "links[3].weight"
        );
        assert_eq!(
            field(&|g| g.links[3].weight = 2.0 * MAX_WEIGHT),
            "links[3].weight"
        );
        assert_eq!(field(&|g| g.links[1].target = 0), "links[1].target");
        assert_eq!(
            field(&|g| g.links[4].innovation = g.links[1].innovation),
            "links[4].innovation"
        );
        assert_eq!(
            field(&|g| {
                let mut l = g.links[2].clone();
                l.innovation = 1_000_000;
                l.enabled = false;
                g.links.push(l);
            }),
            format!("links[{}]", good.links.len())
        );
        // Order: a hidden node after an output, an input after a hidden node.
        assert_eq!(
            field(&|g| {
                let h = g.nodes.remove(3);
                g.nodes.push(h);
            }),
            format!("nodes[{}].kind", good.nodes.len() - 1)
        );
        assert_eq!(field(&|g| g.nodes.swap(2, 3)), "nodes[3].kind");
        // Input count.
        assert_eq!(good.validate(4).unwrap_err().field, "nodes");
        assert_eq!(field(&|g| g.nodes[2].kind = NodeKind::Hidden), "nodes");
        // Modes.
        assert_eq!(field(&|g| g.modes[1].turn = hidden), "modes[1].turn");
        assert_eq!(field(&|g| g.modes[0].thrust = 0), "modes[0].thrust");
        assert_eq!(
            field(&|g| g.modes[1].preference = Some(9999)),
            "modes[1].preference"
        );
        assert_eq!(
            field(&|g| g.modes[1].preference = None),
            "modes[1].preference"
        );
        assert_eq!(field(&|g| g.modes.clear()), "modes");
        assert_eq!(
            field(&|g| {
                g.modes.truncate(1);
                g.arbitration = Arbitration::Multitask;
            }),
            "modes"
        );
        // Sizes.
        assert_eq!(
            field(&|g| {
                let extra = (0..MAX_NODES as u32).map(|i| NodeGene {
                    id: 1_000_000 + i,
                    kind: NodeKind::Output,
                });
                g.nodes.extend(extra);
            }),
            "nodes"
        );
    }

    #[test]
    fn mutation_is_deterministic_for_a_seed() {
        let run = |seed: u64| {
            let mut innov = Innovations::new(38);
            let mut r = rng(seed);
            let mut g = Genome::feature_selective(
                38,
                2,
                false,
                Arbitration::Preference,
                &mut r,
                &mut innov,
            );
            let mut fired = Vec::new();
            for _ in 0..100 {
                fired.push(g.mutate(&MutationRates::default(), &used(&g), &mut r, &mut innov));
            }
            (g, innov, fired)
        };
        assert_eq!(run(42), run(42));
        assert_ne!(run(42).0, run(43).0);
    }

    #[test]
    fn a_lineage_still_validates_and_compiles_after_200_generations() {
        let mut innov = Innovations::new(38);
        let mut r = rng(2024);
        let mut g =
            Genome::feature_selective(38, 2, false, Arbitration::Preference, &mut r, &mut innov);
        let mut ids: HashSet<u32> = g.nodes.iter().map(|n| n.id).collect();
        for _ in 0..200 {
            let mut child = g.clone();
            child.mutate(&MutationRates::default(), &used(&child), &mut r, &mut innov);
            child.validate(38).unwrap();
            check_order(&child, 38);
            g = child;
            for n in &g.nodes {
                ids.insert(n.id);
            }
        }
        assert!(g.n_hidden() > 20, "{}", g.n_hidden());
        assert!(g.n_enabled_links() > 100, "{}", g.n_enabled_links());
        assert!(g.links.iter().any(|l| g.is_recurrent(l)));
        assert!(innov.next_node as usize >= g.nodes.len());
        let net = g.to_desc().compile(38).unwrap();
        assert_eq!(net.n_nodes(), g.nodes.len());
        assert_eq!(net.n_links(), g.n_enabled_links());
        let mut s = vec![0.0; net.n_nodes()];
        let inputs: Vec<f32> = (0..38).map(|i| (i as f32 / 19.0) - 1.0).collect();
        for _ in 0..10 {
            net.activate(&mut s, &inputs);
        }
        assert!(s.iter().all(|v| v.is_finite() && v.abs() <= 1.0));
        let m = net.choose_mode(&s, 0);
        assert!(m < 2);
    }

    #[test]
    fn innovations_observe_moves_past_a_loaded_genome() {
        let mut innov = Innovations::new(3);
        let mut r = rng(1);
        let mut g =
            Genome::feature_selective(3, 1, false, Arbitration::Preference, &mut r, &mut innov);
        for _ in 0..10 {
            g.mutate(&MutationRates::default(), &used(&g), &mut r, &mut innov);
        }
        let mut fresh = Innovations::new(3);
        fresh.observe(&g);
        assert_eq!(fresh, innov);
    }

    // ---- Output modes: new-mode mutation, restriction, cap, deletion ----

    /// A grown genome with `modes` modes (preference outputs), hidden nodes, recurrent links
    /// and links between outputs.
    fn grown(modes: usize, seed: u64) -> (Genome, Innovations, Pcg64Mcg) {
        let mut innov = Innovations::new(6);
        let mut r = rng(seed);
        let mut g =
            Genome::feature_selective(6, modes, false, Arbitration::Preference, &mut r, &mut innov);
        for _ in 0..25 {
            g.mutate(&only(0.5, 1.0, 0.4), &used(&g), &mut r, &mut innov);
        }
        assert!(g.n_hidden() > 3);
        g.validate(6).unwrap();
        (g, innov, r)
    }

    fn no_mutations() -> MutationRates {
        only(0.0, 0.0, 0.0)
    }

    /// What `add_mode` added: the new nodes and links (it only appends).
    fn added(before: &Genome, after: &Genome) -> (Vec<NodeGene>, Vec<LinkGene>) {
        assert_eq!(after.nodes[..before.nodes.len()], before.nodes[..]);
        assert_eq!(after.links[..before.links.len()], before.links[..]);
        (
            after.nodes[before.nodes.len()..].to_vec(),
            after.links[before.links.len()..].to_vec(),
        )
    }

    fn incoming(links: &[LinkGene], target: u32) -> Vec<&LinkGene> {
        links.iter().filter(|l| l.target == target).collect()
    }

    fn is_non_output(g: &Genome, id: u32) -> bool {
        g.nodes
            .iter()
            .any(|n| n.id == id && n.kind != NodeKind::Output)
    }

    /// Checks the new mode's shape and its preference neuron, returns (turn, thrust) ids.
    fn check_new_mode_shape(before: &Genome, after: &Genome) -> (u32, u32) {
        let (nodes, links) = added(before, after);
        assert_eq!(nodes.len(), 3);
        assert!(nodes.iter().all(|n| n.kind == NodeKind::Output));
        assert_eq!(after.modes[..before.modes.len()], before.modes[..]);
        assert_eq!(after.modes.len(), before.modes.len() + 1);
        let m = after.modes.last().unwrap();
        assert_eq!(
            [m.turn, m.thrust, m.preference.unwrap()],
            [nodes[0].id, nodes[1].id, nodes[2].id]
        );
        // The preference neuron: one link from a non-output node, weight in [-1, 1].
        let p = incoming(&links, nodes[2].id);
        assert_eq!(p.len(), 1);
        assert!(is_non_output(after, p[0].source));
        assert!((-1.0..=1.0).contains(&p[0].weight));
        assert!(links.iter().all(|l| l.enabled));
        after.validate(6).unwrap();
        after.to_desc().compile(6).unwrap();
        (m.turn, m.thrust)
    }

    #[test]
    fn mm_p_new_output_k_reads_output_k_of_the_last_mode_with_a_weight_in_plus_minus_two() {
        let (g, mut innov, mut r) = grown(2, 1);
        let last = g.modes.last().unwrap().clone();
        let (mut lo, mut hi) = (0.0f32, 0.0f32);
        for _ in 0..300 {
            let mut c = g.clone();
            c.add_mode(
                NewMode::Previous,
                &MutationRates::default(),
                &mut r,
                &mut innov,
            );
            let (turn, thrust) = check_new_mode_shape(&g, &c);
            let (_, links) = added(&g, &c);
            assert_eq!(links.len(), 3);
            for (new, old) in [(turn, last.turn), (thrust, last.thrust)] {
                let inc = incoming(&links, new);
                assert_eq!(inc.len(), 1);
                assert_eq!(inc[0].source, old);
                assert!((-2.0..=2.0).contains(&inc[0].weight));
                lo = lo.min(inc[0].weight);
                hi = hi.max(inc[0].weight);
            }
        }
        assert!(lo < -1.9 && hi > 1.9, "{lo} {hi}");
    }

    #[test]
    fn mm_r_new_outputs_each_read_a_random_non_output_node_with_a_weight_in_plus_minus_two() {
        let (g, mut innov, mut r) = grown(2, 2);
        let mut sources = HashSet::new();
        let (mut lo, mut hi) = (0.0f32, 0.0f32);
        for _ in 0..400 {
            let mut c = g.clone();
            c.add_mode(
                NewMode::Random,
                &MutationRates::default(),
                &mut r,
                &mut innov,
            );
            let (turn, thrust) = check_new_mode_shape(&g, &c);
            let (_, links) = added(&g, &c);
            assert_eq!(links.len(), 3);
            for new in [turn, thrust] {
                let inc = incoming(&links, new);
                assert_eq!(inc.len(), 1);
                assert!(is_non_output(&g, inc[0].source));
                assert!((-2.0..=2.0).contains(&inc[0].weight));
                sources.insert(inc[0].source);
                lo = lo.min(inc[0].weight);
                hi = hi.max(inc[0].weight);
            }
        }
        // Every input and hidden node is drawn.
        assert_eq!(sources.len(), g.n_non_output());
        assert!(lo < -1.9 && hi > 1.9, "{lo} {hi}");
    }

    #[test]
    fn mm_d_new_outputs_copy_every_enabled_incoming_link_of_a_random_mode_with_the_same_weights() {
        let (mut g, mut innov, mut r) = grown(3, 3);
        // A disabled link into a mode output, self-links and a cross-link between a mode's own
        // outputs, so the copy rule is exercised in full.
        let m1 = g.modes[1].clone();
        for (s, t) in [
            (m1.turn, m1.turn),
            (m1.thrust, m1.turn),
            (m1.turn, m1.thrust),
        ] {
            if !g.links.iter().any(|l| l.source == s && l.target == t) {
                g.push_link(&mut innov, s, t, 0.75);
            }
        }
        let disabled = g.links.iter().position(|l| l.target == m1.thrust).unwrap();
        g.links[disabled].enabled = false;
        g.validate(6).unwrap();
        let mut copied_modes = HashSet::new();
        for _ in 0..60 {
            let mut c = g.clone();
            c.add_mode(
                NewMode::Duplicate,
                &MutationRates::default(),
                &mut r,
                &mut innov,
            );
            let (turn, thrust) = check_new_mode_shape(&g, &c);
            let (_, links) = added(&g, &c);
            // Which mode was copied: the one whose enabled incoming links match.
            let expect = |m: &ModeDesc| {
                let own = |id: u32| {
                    if id == m.turn {
                        turn
                    } else if id == m.thrust {
                        thrust
                    } else {
                        id
                    }
                };
                let mut v = Vec::new();
                for (old, new) in [(m.turn, turn), (m.thrust, thrust)] {
                    for l in g.links.iter().filter(|l| l.enabled && l.target == old) {
                        v.push((own(l.source), new, l.weight));
                    }
                }
                v
            };
            let got: Vec<(u32, u32, f32)> = links
                .iter()
                .filter(|l| l.target == turn || l.target == thrust)
                .map(|l| (l.source, l.target, l.weight))
                .collect();
            let which: Vec<usize> = (0..g.modes.len())
                .filter(|&m| expect(&g.modes[m]) == got)
                .collect();
            assert_eq!(which.len(), 1, "{got:?}");
            copied_modes.insert(which[0]);
        }
        assert_eq!(copied_modes.len(), 3);
    }

    #[test]
    fn mm_d_duplicate_computes_the_same_outputs_as_its_original() {
        // One mode reading inputs, a hidden node and its own outputs (self and cross links).
        let (mut g, mut innov, mut r) = grown(1, 4);
        let m = g.modes[0].clone();
        let outputs: HashSet<u32> = g
            .nodes
            .iter()
            .filter(|n| n.kind == NodeKind::Output)
            .map(|n| n.id)
            .collect();
        // No other output feeds the mode (its order relative to the copy would differ).
        g.links.retain(|l| {
            !((l.target == m.turn || l.target == m.thrust) && outputs.contains(&l.source))
        });
        g.push_link(&mut innov, m.turn, m.turn, 0.9);
        g.push_link(&mut innov, m.thrust, m.turn, -0.7);
        g.push_link(&mut innov, m.turn, m.thrust, 1.3);
        g.validate(6).unwrap();
        let mut c = g.clone();
        c.add_mode(
            NewMode::Duplicate,
            &MutationRates::default(),
            &mut r,
            &mut innov,
        );
        let net = c.to_desc().compile(6).unwrap();
        let pos = |id: u32| c.nodes.iter().position(|n| n.id == id).unwrap();
        let (a, b) = (c.modes[0].clone(), c.modes[1].clone());
        let mut state = vec![0.0; net.n_nodes()];
        for t in 0..20 {
            let inputs: Vec<f32> = (0..6)
                .map(|i| ((t * 7 + i * 3) % 11) as f32 / 5.0 - 1.0)
                .collect();
            net.activate(&mut state, &inputs);
            assert_eq!(state[pos(a.turn)], state[pos(b.turn)], "step {t}");
            assert_eq!(state[pos(a.thrust)], state[pos(b.thrust)], "step {t}");
        }
    }

    #[test]
    fn a_single_mode_without_a_preference_output_gets_one_when_a_second_mode_is_added() {
        for kind in NewMode::ALL {
            let mut innov = Innovations::new(6);
            let mut r = rng(5);
            let g =
                Genome::feature_selective(6, 1, false, Arbitration::Preference, &mut r, &mut innov);
            assert_eq!(g.modes[0].preference, None);
            let mut c = g.clone();
            c.add_mode(kind, &MutationRates::default(), &mut r, &mut innov);
            // The retrofitted preference comes first, then the new mode's three outputs.
            let (nodes, links) = added(&g, &c);
            assert_eq!(nodes.len(), 4);
            let p0 = c.modes[0]
                .preference
                .expect("mode 0 got a preference output");
            assert_eq!(p0, nodes[0].id);
            let inc = incoming(&links, p0);
            assert_eq!(inc.len(), 1);
            assert!(is_non_output(&c, inc[0].source));
            assert!((-1.0..=1.0).contains(&inc[0].weight));
            assert_eq!(c.modes[0].turn, g.modes[0].turn);
            assert!(c.modes.iter().all(|m| m.preference.is_some()));
            c.validate(6).unwrap();
            // Under softmax arbitration too.
            let mut s = g.clone();
            s.arbitration = Arbitration::softmax();
            s.add_mode(kind, &MutationRates::default(), &mut r, &mut innov);
            s.validate(6).unwrap();
        }
    }

    #[test]
    fn the_restriction_blocks_a_new_mode_while_the_least_used_mode_is_under_its_share() {
        // 2 modes: the share is 1 / 20 of the steps.
        assert!(!least_used_share_allows_new_mode(&[100, 5], 10)); // 5/105 < 1/20
        assert!(least_used_share_allows_new_mode(&[95, 5], 10)); // exactly 1/20
        assert!(least_used_share_allows_new_mode(&[100, 6], 10));
        assert!(!least_used_share_allows_new_mode(&[0, 100], 10));
        // 3 modes: 1 / 30.
        assert!(!least_used_share_allows_new_mode(&[500, 467, 33], 10)); // 990 < 1000
        assert!(least_used_share_allows_new_mode(&[500, 434, 34], 10)); // 1020 >= 968
        // One mode always has all its steps; no steps at all, or no usage, blocks.
        assert!(least_used_share_allows_new_mode(&[1], 10));
        assert!(!least_used_share_allows_new_mode(&[0], 10));
        assert!(!least_used_share_allows_new_mode(&[], 10));

        let (g, mut innov, mut r) = grown(2, 6);
        let rates = MutationRates {
            new_mode_previous: 1.0,
            restrict_new_mode: true,
            ..no_mutations()
        };
        let mut c = g.clone();
        let m = c.mutate(&rates, &[100, 5], &mut r, &mut innov);
        assert!(m.new_mode_blocked && !m.new_mode_previous);
        assert_eq!(c, g);
        let m = c.mutate(&rates, &[95, 5], &mut r, &mut innov);
        assert!(m.new_mode_previous && !m.new_mode_blocked);
        assert_eq!(c.modes.len(), 3);
        // Without the restriction the same usage does not block.
        let mut c = g.clone();
        let free = MutationRates {
            restrict_new_mode: false,
            ..rates
        };
        assert!(
            c.mutate(&free, &[100, 5], &mut r, &mut innov)
                .new_mode_previous
        );
    }

    #[test]
    fn the_cap_blocks_new_modes_once_a_genome_has_max_modes() {
        let (mut g, mut innov, mut r) = grown(1, 7);
        let rates = MutationRates {
            new_mode_previous: 1.0,
            new_mode_random: 1.0,
            new_mode_duplicate: 1.0,
            max_modes: 4,
            ..no_mutations()
        };
        // One call may add up to three modes (each variant independently) but never passes the cap.
        let m = g.mutate(&rates, &used(&g), &mut r, &mut innov);
        assert!(m.new_mode_previous && m.new_mode_random && m.new_mode_duplicate);
        assert_eq!(g.modes.len(), 4);
        let before = g.clone();
        let m = g.mutate(&rates, &used(&g), &mut r, &mut innov);
        assert!(m.new_mode_blocked);
        assert!(!(m.new_mode_previous || m.new_mode_random || m.new_mode_duplicate));
        assert_eq!(g, before);
    }

    #[test]
    fn mode_deletion_removes_exactly_the_modes_outputs_and_the_links_into_them() {
        let (mut g, mut innov, mut r) = grown(2, 8);
        for kind in [NewMode::Previous, NewMode::Duplicate, NewMode::Random] {
            g.add_mode(kind, &MutationRates::default(), &mut r, &mut innov);
        }
        // Links out of mode 1's outputs into hidden nodes and other modes, too.
        let m1 = g.modes[1].clone();
        let hidden = g
            .nodes
            .iter()
            .find(|n| n.kind == NodeKind::Hidden)
            .unwrap()
            .id;
        g.push_link(&mut innov, m1.thrust, hidden, 0.5);
        g.push_link(&mut innov, m1.preference.unwrap(), g.modes[3].turn, -0.5);
        g.validate(6).unwrap();
        for m in 0..g.modes.len() {
            let mut c = g.clone();
            c.delete_mode(m);
            let gone = &g.modes[m];
            let ids: HashSet<u32> = [gone.turn, gone.thrust, gone.preference.unwrap()].into();
            let nodes: Vec<NodeGene> = g
                .nodes
                .iter()
                .filter(|n| !ids.contains(&n.id))
                .cloned()
                .collect();
            assert_eq!(c.nodes, nodes);
            assert_eq!(c.nodes.len(), g.nodes.len() - 3);
            let links: Vec<LinkGene> = g
                .links
                .iter()
                .filter(|l| !ids.contains(&l.target) && !ids.contains(&l.source))
                .cloned()
                .collect();
            assert_eq!(c.links, links);
            let mut modes = g.modes.clone();
            modes.remove(m);
            assert_eq!(c.modes, modes);
            c.validate(6).unwrap();
            let net = c.to_desc().compile(6).unwrap();
            assert_eq!(net.modes().len(), 4);
        }
    }

    #[test]
    fn mode_deletion_by_mutation_removes_the_least_used_mode_ties_the_newest() {
        assert_eq!(least_used_mode(&[5, 1, 7]), Some(1));
        assert_eq!(least_used_mode(&[0, 4, 0]), Some(2));
        assert_eq!(least_used_mode(&[]), None);
        let (g, mut innov, mut r) = grown(3, 9);
        let rates = MutationRates {
            delete_mode: 1.0,
            ..no_mutations()
        };
        let mut c = g.clone();
        let m = c.mutate(&rates, &[30, 2, 9], &mut r, &mut innov);
        assert_eq!(m.deleted_mode, Some(1));
        let mut expect = g.clone();
        expect.delete_mode(1);
        assert_eq!(c, expect);
        // Down to one mode, never below.
        let m = c.mutate(&rates, &[0, 0], &mut r, &mut innov);
        assert_eq!(m.deleted_mode, Some(1));
        let before = c.clone();
        let m = c.mutate(&rates, &[10], &mut r, &mut innov);
        assert_eq!(m.deleted_mode, None);
        assert_eq!(c, before);
        c.validate(6).unwrap();
    }

    #[test]
    fn multitask_genomes_never_gain_or_lose_modes() {
        let mut innov = Innovations::new(6);
        let mut r = rng(10);
        let g = Genome::feature_selective(6, 2, false, Arbitration::Multitask, &mut r, &mut innov);
        let rates = MutationRates {
            new_mode_previous: 1.0,
            delete_mode: 1.0,
            ..no_mutations()
        };
        let mut c = g.clone();
        let m = c.mutate(&rates, &[10, 0], &mut r, &mut innov);
        assert!(m.new_mode_blocked && m.deleted_mode.is_none());
        assert_eq!(c, g);
    }

    #[test]
    fn mode_mutation_rates_fire_at_their_rates_and_a_zero_rate_draws_nothing() {
        let (g, innov, r) = grown(2, 11);
        // Rates 0 draw nothing: the generator is where mutations without modes leave it.
        let (mut a, mut b) = (r.clone(), r.clone());
        let (mut ia, mut ib) = (innov.clone(), innov.clone());
        let (mut ga, mut gb) = (g.clone(), g.clone());
        let old_style = MutationRates {
            max_modes: 7,
            restrict_new_mode: true,
            ..MutationRates::default()
        };
        ga.mutate(&MutationRates::default(), &used(&g), &mut a, &mut ia);
        gb.mutate(&old_style, &used(&g), &mut b, &mut ib);
        assert_eq!((ga, ia), (gb, ib));
        assert_eq!(a.random::<u64>(), b.random::<u64>());
        // Each variant fires at its own rate.
        let rates = MutationRates {
            new_mode_previous: 0.1,
            new_mode_random: 0.3,
            new_mode_duplicate: 0.5,
            delete_mode: 0.2,
            ..no_mutations()
        };
        let (mut p, mut rr, mut d, mut del) = (0, 0, 0, 0);
        let mut r = r;
        let mut innov = innov;
        let trials = 4000;
        for _ in 0..trials {
            let mut c = g.clone();
            let m = c.mutate(&rates, &used(&g), &mut r, &mut innov);
            p += m.new_mode_previous as usize;
            rr += m.new_mode_random as usize;
            d += m.new_mode_duplicate as usize;
            del += m.deleted_mode.is_some() as usize;
            let added = m.new_mode_previous as usize
                + m.new_mode_random as usize
                + m.new_mode_duplicate as usize;
            assert_eq!(c.modes.len(), 2 + added - m.deleted_mode.is_some() as usize);
        }
        let f = |k: usize| k as f64 / trials as f64;
        assert!((f(p) - 0.1).abs() < 0.02, "{}", f(p));
        assert!((f(rr) - 0.3).abs() < 0.03, "{}", f(rr));
        assert!((f(d) - 0.5).abs() < 0.03, "{}", f(d));
        assert!((f(del) - 0.2).abs() < 0.03, "{}", f(del));
    }

    #[test]
    fn a_lineage_with_every_mode_mutation_stays_valid() {
        let mut innov = Innovations::new(38);
        let mut r = rng(77);
        let mut g =
            Genome::feature_selective(38, 1, false, Arbitration::softmax(), &mut r, &mut innov);
        let rates = MutationRates {
            new_mode_previous: 0.1,
            new_mode_random: 0.1,
            new_mode_duplicate: 0.1,
            delete_mode: 0.15,
            max_modes: 6,
            ..MutationRates::default()
        };
        let mut most = 1;
        for step in 0..300u64 {
            // Some made-up usage, uneven across modes.
            let usage: Vec<u64> = (0..g.modes.len() as u64)
                .map(|m| (step * 7 + m * 13) % 50)
                .collect();
            g.mutate(&rates, &usage, &mut r, &mut innov);
            g.validate(38).unwrap();
            check_order(&g, 38);
            assert!(g.modes.len() <= 6);
            most = most.max(g.modes.len());
        }
        assert!(most >= 3, "{most}");
        let net = g.to_desc().compile(38).unwrap();
        let mut s = vec![0.0; net.n_nodes()];
        net.activate(&mut s, &[0.5; 38]);
        assert!(net.draw_mode(&s, 0, &mut r) < g.modes.len());
    }

    #[test]
    fn network_config_and_mode_rates_validate_naming_the_field() {
        let ok = NetworkConfig::default();
        ok.validate(&MutationRates::default()).unwrap();
        let field = |n: NetworkConfig, m: MutationRates| n.validate(&m).unwrap_err().field;
        let multitask = NetworkConfig {
            modes: 2,
            arbitration: Arbitration::Multitask,
            preference: false,
        };
        multitask.validate(&MutationRates::default()).unwrap();
        assert_eq!(
            field(
                NetworkConfig {
                    modes: 1,
                    ..multitask
                },
                MutationRates::default()
            ),
            "network.modes"
        );
        assert_eq!(
            field(
                multitask,
                MutationRates {
                    new_mode_random: 0.1,
                    ..MutationRates::default()
                }
            ),
            "mutation.new_mode_random"
        );
        assert_eq!(
            field(NetworkConfig { modes: 0, ..ok }, MutationRates::default()),
            "network.modes"
        );
        assert_eq!(
            field(
                NetworkConfig {
                    arbitration: Arbitration::Softmax { temperature: 0.0 },
                    ..ok
                },
                MutationRates::default()
            ),
            "network.arbitration.temperature"
        );
        assert_eq!(
            field(
                NetworkConfig { modes: 3, ..ok },
                MutationRates {
                    max_modes: 2,
                    ..MutationRates::default()
                }
            ),
            "mutation.max_modes"
        );
        let bad = |f: fn(&mut MutationRates)| {
            let mut m = MutationRates::default();
            f(&mut m);
            m.validate().unwrap_err().field
        };
        assert_eq!(bad(|m| m.new_mode_previous = 1.5), "new_mode_previous");
        assert_eq!(bad(|m| m.new_mode_duplicate = -0.5), "new_mode_duplicate");
        assert_eq!(bad(|m| m.delete_mode = f64::NAN), "delete_mode");
        assert_eq!(bad(|m| m.max_modes = 0), "max_modes");
        assert_eq!(bad(|m| m.max_modes = 256), "max_modes");
        // RON: every new field has its default.
        let n: NetworkConfig = ron::from_str("(arbitration: softmax(temperature: 0.5))").unwrap();
        assert_eq!(n.modes, 1);
        assert_eq!(n.arbitration, Arbitration::Softmax { temperature: 0.5 });
        let m: MutationRates = ron::from_str("(new_mode_previous: 0.1)").unwrap();
        assert_eq!(m.max_modes, MAX_MODES);
        assert!(!m.restrict_new_mode);
    }
}
