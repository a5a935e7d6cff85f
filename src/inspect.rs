//! `mmevo inspect`: what a genome holds (nodes by kind, links, modes) and its network as a
//! Graphviz DOT graph, inputs named by sensor (battle.md, "Sensors") and outputs by mode.

use crate::genome::Genome;
use mmevo_systems::{Arbitration, N_INPUTS, NodeKind};
use std::collections::HashMap;
use std::fmt::Write as _;

/// The names of the 38 Battle-domain inputs, by index (battle.md, "Sensors").
pub const SENSOR_NAMES: [&str; N_INPUTS] = [
    "bias",
    "difference from opponent heading",
    "angle to opponent",
    "yelp of pain",
    "just received hit",
    "shout of encouragement",
    "just delivered hit",
    "opponent out of control",
    "in front of opponent",
    "very close bat",
    "close bat",
    "difference from teammate heading, slot 0",
    "difference from teammate heading, slot 1",
    "difference from teammate heading, slot 2",
    "difference from teammate heading, slot 3",
    "angle to teammate, slot 0",
    "angle to teammate, slot 1",
    "angle to teammate, slot 2",
    "angle to teammate, slot 3",
    "teammate just delivered hit, slot 0",
    "teammate just delivered hit, slot 1",
    "teammate just delivered hit, slot 2",
    "teammate just delivered hit, slot 3",
    "opponent ray 0",
    "opponent ray +pi/8",
    "opponent ray -pi/8",
    "opponent ray +pi/4",
    "opponent ray -pi/4",
    "monster ray 0",
    "monster ray +pi/8",
    "monster ray -pi/8",
    "monster ray +pi/4",
    "monster ray -pi/4",
    "bat ray 0",
    "bat ray +pi/8",
    "bat ray -pi/8",
    "bat ray +pi/4",
    "bat ray -pi/4",
];

/// What an output node does: `(mode, role)` pairs, role `turn`, `thrust` or `preference`.
fn output_roles(g: &Genome) -> HashMap<u32, Vec<(usize, &'static str)>> {
    let mut roles: HashMap<u32, Vec<(usize, &'static str)>> = HashMap::new();
    for (m, mode) in g.modes.iter().enumerate() {
        roles.entry(mode.turn).or_default().push((m, "turn"));
        roles.entry(mode.thrust).or_default().push((m, "thrust"));
        if let Some(p) = mode.preference {
            roles.entry(p).or_default().push((m, "preference"));
        }
    }
    roles
}

/// The label of node `id` (position `pos` in node order).
pub fn node_label(
    g: &Genome,
    roles: &HashMap<u32, Vec<(usize, &'static str)>>,
    pos: usize,
) -> String {
    let n = &g.nodes[pos];
    match n.kind {
        NodeKind::Input => match SENSOR_NAMES.get(pos) {
            Some(s) => s.to_string(),
            None => format!("input {}", n.id),
        },
        NodeKind::Hidden => format!("hidden {}", n.id),
        NodeKind::Output => match roles.get(&n.id) {
            Some(r) => r
                .iter()
                .map(|(m, role)| format!("mode {m} {role}"))
                .collect::<Vec<_>>()
                .join(", "),
            None => format!("output {} (unused)", n.id),
        },
    }
}

/// Counts of a genome's parts.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GenomeCounts {
    pub inputs: usize,
    pub hidden: usize,
    pub outputs: usize,
    pub links_enabled: usize,
    pub links_disabled: usize,
    /// Enabled links that are recurrent (target not after source in node order).
    pub links_recurrent: usize,
    pub modes: usize,
}

pub fn counts(g: &Genome) -> GenomeCounts {
    let kind = |k: NodeKind| g.nodes.iter().filter(|n| n.kind == k).count();
    GenomeCounts {
        inputs: kind(NodeKind::Input),
        hidden: kind(NodeKind::Hidden),
        outputs: kind(NodeKind::Output),
        links_enabled: g.links.iter().filter(|l| l.enabled).count(),
        links_disabled: g.links.iter().filter(|l| !l.enabled).count(),
        links_recurrent: g
            .links
            .iter()
            .filter(|l| l.enabled && g.is_recurrent(l))
            .count(),
        modes: g.modes.len(),
    }
}

/// A plain-text summary of a genome.
pub fn summary(g: &Genome) -> String {
    let c = counts(g);
    let roles = output_roles(g);
    let pos: HashMap<u32, usize> = g.nodes.iter().enumerate().map(|(i, n)| (n.id, i)).collect();
    let label = |id: u32| {
        pos.get(&id)
            .map_or(format!("node {id}"), |&p| node_label(g, &roles, p))
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "nodes  {} ({} inputs, {} hidden, {} outputs)",
        g.nodes.len(),
        c.inputs,
        c.hidden,
        c.outputs
    );
    let _ = writeln!(
        s,
        "links  {} ({} enabled, {} disabled; {} of the enabled recurrent)",
        g.links.len(),
        c.links_enabled,
        c.links_disabled,
        c.links_recurrent
    );
    let arb = match g.arbitration {
        Arbitration::Preference => "highest preference".to_string(),
        Arbitration::Multitask => "multitask (the task picks the mode)".to_string(),
        Arbitration::Softmax { temperature } => format!("softmax, temperature {temperature}"),
    };
    let _ = writeln!(s, "modes  {} (arbitration: {arb})", c.modes);
    for (m, mode) in g.modes.iter().enumerate() {
        let _ = writeln!(
            s,
            "  mode {m}: turn node {}, thrust node {}{}",
            mode.turn,
            mode.thrust,
            mode.preference
                .map_or(String::new(), |p| format!(", preference node {p}"))
        );
    }
    // Which sensors the network reads at all.
    let mut used: Vec<usize> = g
        .links
        .iter()
        .filter(|l| l.enabled)
        .filter_map(|l| pos.get(&l.source).copied())
        .filter(|&p| g.nodes[p].kind == NodeKind::Input)
        .collect();
    used.sort_unstable();
    used.dedup();
    let _ = writeln!(s, "inputs read by enabled links: {}", used.len());
    for p in used {
        let _ = writeln!(s, "  {:>2} {}", p, node_label(g, &roles, p));
    }
    let _ = writeln!(s, "links (enabled, by innovation):");
    for l in g.links.iter().filter(|l| l.enabled) {
        let _ = writeln!(
            s,
            "  {:>5}  {} -> {}  {:+.4}{}",
            l.innovation,
            label(l.source),
            label(l.target),
            l.weight,
            if g.is_recurrent(l) {
                "  (recurrent)"
            } else {
                ""
            }
        );
    }
    s
}

fn dot_escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

/// The network as a Graphviz DOT graph: inputs left (only those some link uses, unless
/// `all_inputs`), outputs right, links labelled by weight (red negative, blue positive, width by
/// magnitude), recurrent links dashed, disabled links grey and dotted.
pub fn dot(g: &Genome, all_inputs: bool) -> String {
    let roles = output_roles(g);
    let pos: HashMap<u32, usize> = g.nodes.iter().enumerate().map(|(i, n)| (n.id, i)).collect();
    let used: std::collections::HashSet<u32> =
        g.links.iter().flat_map(|l| [l.source, l.target]).collect();
    let mut s = String::from(
        "digraph genome {\n  rankdir=LR;\n  fontname=\"DejaVu Sans\";\n  node [fontname=\"DejaVu Sans\", fontsize=10];\n  edge [fontname=\"DejaVu Sans\", fontsize=8];\n",
    );
    let group = |kind: NodeKind, name: &str, attrs: &str, s: &mut String| {
        // Inputs and outputs each in one column; hidden nodes free to chain.
        let rank = if kind == NodeKind::Hidden {
            ""
        } else {
            "\n    rank=same;"
        };
        let _ = writeln!(
            s,
            "  subgraph cluster_{name} {{\n    label=\"{name}\";\n    color=lightgrey;{rank}"
        );
        for (p, n) in g.nodes.iter().enumerate() {
            if n.kind != kind || (kind == NodeKind::Input && !all_inputs && !used.contains(&n.id)) {
                continue;
            }
            let _ = writeln!(
                s,
                "    n{} [label=\"{}\"{attrs}];",
                n.id,
                dot_escape(&match n.kind {
                    NodeKind::Hidden => format!("hidden [{}]", n.id),
                    _ => format!("{} [{}]", node_label(g, &roles, p), n.id),
                })
            );
        }
        s.push_str("  }\n");
    };
    group(
        NodeKind::Input,
        "inputs",
        ", shape=box, style=filled, fillcolor=\"#e8f0ff\"",
        &mut s,
    );
    group(NodeKind::Hidden, "hidden", ", shape=ellipse", &mut s);
    group(
        NodeKind::Output,
        "outputs",
        ", shape=box, style=filled, fillcolor=\"#fff0d8\"",
        &mut s,
    );
    for l in &g.links {
        if !pos.contains_key(&l.source) || !pos.contains_key(&l.target) {
            continue;
        }
        let colour = if !l.enabled {
            "grey"
        } else if l.weight < 0.0 {
            "#c03030"
        } else {
            "#3050c0"
        };
        let style = if !l.enabled {
            "dotted"
        } else if g.is_recurrent(l) {
            "dashed"
        } else {
            "solid"
        };
        let width = 0.5 + 2.5 * (l.weight.abs() / 5.0).min(1.0);
        let _ = writeln!(
            s,
            "  n{} -> n{} [label=\"{:+.2}\", color=\"{colour}\", style={style}, penwidth={width:.2}{}];",
            l.source,
            l.target,
            l.weight,
            if g.is_recurrent(l) && l.enabled {
                ", constraint=false"
            } else {
                ""
            }
        );
    }
    s.push_str("}\n");
    s
}
