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
    Arbitration, FieldError, LinkDesc, MAX_LINKS, MAX_NODES, MAX_WEIGHT, ModeDesc, NetworkDesc,
    NodeDesc, NodeKind,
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

    fn node(&mut self) -> u32 {
        let id = self.next_node;
        self.next_node += 1;
        id
    }

    fn link(&mut self) -> u64 {
        let i = self.next_link;
        self.next_link += 1;
        i
    }
}

/// Mutation rates (evolution.md, "Mutations"). Every field has the spec's default.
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
}

impl Default for MutationRates {
    fn default() -> Self {
        MutationRates {
            weight: 0.9,
            weight_link_probability: 0.5,
            weight_sigma: 0.5,
            add_link: 0.6,
            splice: 0.3,
        }
    }
}

impl MutationRates {
    /// Probabilities must lie in [0, 1] and sigma be finite and >= 0; errors name the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        for (field, p) in [
            ("weight", self.weight),
            ("weight_link_probability", self.weight_link_probability),
            ("add_link", self.add_link),
            ("splice", self.splice),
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
        Ok(())
    }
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
    /// under preference arbitration (multitask arbitration does not read preferences). Each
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
        let with_preference = preference || (modes > 1 && arbitration == Arbitration::Preference);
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
    /// perturbation, add link, splice. Returns what changed.
    ///
    /// - Weights: each link (enabled or not), with probability `weight_link_probability`, gets
    ///   `+ N(0, weight_sigma)`, clamped to `[-MAX_WEIGHT, MAX_WEIGHT]`.
    /// - Add link: a new link drawn uniformly among the (source, target) pairs with any source
    ///   and a non-input target that no existing link (enabled or not) joins; this is the same as
    ///   drawing a uniform node and a uniform non-input node until the pair is new. Recurrent
    ///   links, self-links included, are allowed. Weight uniform in [-1, 1]. No pair: nothing.
    /// - Splice: a uniformly random enabled link is disabled and replaced by a new hidden node
    ///   placed after every hidden node and before the first output, with a link of weight 1 from
    ///   the old source and a link with the old weight to the old target (appended in that
    ///   order). No enabled link: nothing.
    ///
    /// Random draws, in order: the weight rate, one per link if it fired, and one normal per
    /// perturbed link; the add-link rate, then one pair index and a weight if it fired and a pair
    /// exists; the splice rate, then one link index if it fired and an enabled link exists.
    ///
    /// Panics if `rates` fails [`MutationRates::validate`].
    pub fn mutate(
        &mut self,
        rates: &MutationRates,
        rng: &mut impl Rng,
        innov: &mut Innovations,
    ) -> Mutations {
        if let Err(e) = rates.validate() {
            panic!("invalid mutation rates: {e}");
        }
        let mut fired = Mutations::default();
        if rng.random_bool(rates.weight) {
            fired.weights = self.perturb_weights(rates, rng);
        }
        if rng.random_bool(rates.add_link) {
            fired.add_link = self.add_link(rng, innov);
        }
        if rng.random_bool(rates.splice) {
            fired.splice = self.splice(rng, innov);
        }
        fired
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

    fn add_link(&mut self, rng: &mut impl Rng, innov: &mut Innovations) -> bool {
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
        let weight = rng.random_range(-1.0f32..=1.0);
        self.links.push(LinkGene {
            innovation: innov.link(),
            source,
            target,
            weight,
            enabled: true,
        });
        true
    }

    fn splice(&mut self, rng: &mut impl Rng, innov: &mut Innovations) -> bool {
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
            weight: 1.0,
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
        if self.nodes.len() > MAX_NODES {
            return Err(FieldError::new(
                "nodes",
                format!(
                    "{} nodes: at most {MAX_NODES} are allowed",
                    self.nodes.len()
                ),
            ));
        }
        if self.links.len() > MAX_LINKS {
            return Err(FieldError::new(
                "links",
                format!(
                    "{} links: at most {MAX_LINKS} are allowed",
                    self.links.len()
                ),
            ));
        }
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
                        l.weight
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
    use mmevo_systems::math::tanh;
    use rand::SeedableRng;
    use rand_pcg::Pcg64Mcg;

    fn rng(seed: u64) -> Pcg64Mcg {
        Pcg64Mcg::seed_from_u64(seed)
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
            let m = g.mutate(&rates, &mut r, &mut innov);
            assert!(m.add_link, "pair {added} should have been possible");
            g.validate(2).unwrap();
        }
        let pairs: HashSet<(u32, u32)> = g.links.iter().map(|l| (l.source, l.target)).collect();
        assert_eq!(pairs.len(), 8);
        assert_eq!(g.links.len(), 8);
        let before = g.clone();
        let m = g.mutate(&rates, &mut r, &mut innov);
        assert!(!m.add_link);
        assert_eq!(g, before);

        // In a larger genome, many additions never repeat a pair.
        let mut innov = Innovations::new(5);
        let mut g =
            Genome::feature_selective(5, 2, false, Arbitration::Preference, &mut r, &mut innov);
        for _ in 0..200 {
            g.mutate(&only(0.0, 1.0, 0.3), &mut r, &mut innov);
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
        g.mutate(&only(0.0, 0.0, 1.0), &mut r, &mut innov);
        let (mut recurrent, mut self_links) = (0, 0);
        for _ in 0..15 {
            if !g.mutate(&only(0.0, 1.0, 0.0), &mut r, &mut innov).add_link {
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
        let m = g.mutate(&only(0.0, 0.0, 1.0), &mut r, &mut innov);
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
            let m = g.mutate(&only(0.0, 0.5, 1.0), &mut r, &mut innov);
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
            let m = g.mutate(&rates, &mut r, &mut innov);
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
            let m = g.mutate(&rates, &mut r, &mut innov);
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
                g.mutate(&only(0.0, 0.0, 0.0), &mut r, &mut innov),
                Mutations::default()
            );
            assert_eq!(g, before);
        }
        for _ in 0..20 {
            let rates = MutationRates {
                weight_link_probability: 1.0,
                ..only(1.0, 1.0, 1.0)
            };
            let m = g.mutate(&rates, &mut r, &mut innov);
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
            g.mutate(&MutationRates::default(), &mut r, &mut innov);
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
    }

    #[test]
    fn validate_rejects_dangling_links_duplicate_ids_nan_weights_and_other_faults() {
        let mut innov = Innovations::new(3);
        let mut r = rng(8);
        let mut good =
            Genome::feature_selective(3, 2, false, Arbitration::Preference, &mut r, &mut innov);
        for _ in 0..5 {
            good.mutate(&only(0.5, 1.0, 1.0), &mut r, &mut innov);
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
                fired.push(g.mutate(&MutationRates::default(), &mut r, &mut innov));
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
            child.mutate(&MutationRates::default(), &mut r, &mut innov);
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
            g.mutate(&MutationRates::default(), &mut r, &mut innov);
        }
        let mut fresh = Innovations::new(3);
        fresh.observe(&g);
        assert_eq!(fresh, innov);
    }
}
