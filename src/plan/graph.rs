//! Steps 3 and 4 of the method: the skeleton as a graph, and candidate paths.
//!
//! Nodes are junctions (paper eq. 11: `S(P1) >= 3` and `3 <= N(P1) <= 5`; 8-adjacent
//! branch pixels form one junction), end points (one neighbour) and the projections
//! S', D', G' of the defined points. Segments are the pixel chains between nodes.
//!
//! Two departures, both so that a candidate is identified by its node sequence (which
//! is what becomes control points): a segment that joins two nodes already joined
//! (two ways round a mountain) is split at its middle pixel by an extra node, and a
//! loop from a node back to itself is split at its thirds. Without them the two ways
//! round would give the same control points.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap, HashSet};

use rayon::prelude::*;

use super::free::FreeMask;
use super::thinning::{neighbour_count, neighbours, transitions};

/// What a graph node is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeKind {
    /// One or more adjacent branch pixels (eq. 11).
    Junction,
    /// A skeleton pixel with exactly one neighbour.
    End,
    /// The projection of S (0), D (1) or G (2) that is not already a junction or end.
    Defined,
    /// Splits a parallel segment or a loop (see the module docs).
    Mid,
}

#[derive(Debug, Clone, PartialEq)]
pub struct GraphNode {
    pub kind: NodeKind,
    /// Skeleton pixels (col, row) of the node.
    pub pixels: Vec<(usize, usize)>,
    /// Node position in local metres (mean of its pixel centres).
    pub pos_m: [f64; 2],
}

#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    pub a: usize,
    pub b: usize,
    /// Pixel chain from a node pixel of `a` to a node pixel of `b`, both included.
    pub pixels: Vec<(usize, usize)>,
    pub length_m: f64,
}

/// The skeleton graph: nodes and the segments between them.
#[derive(Debug, Clone)]
pub struct SkeletonGraph {
    pub nodes: Vec<GraphNode>,
    pub segments: Vec<Segment>,
    /// Graph nodes of S', D', G' (empty when built without defined points).
    pub defined: Vec<usize>,
    /// Skeleton pixels of S', D', G'.
    pub defined_pixels: Vec<(usize, usize)>,
    /// Chains that ran into an already traced chain without reaching a node (should be
    /// 0 on Zhang–Suen skeletons; kept as a diagnostic for the tests).
    pub dead_ends: usize,
}

/// Why a defined point (0 = start, 1 = direction, 2 = goal) cannot be projected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProjectError {
    /// Outside the mask (the DEM).
    Outside,
    /// In a blocked cell: terrain + clearance reaches the skeleton altitude, or nodata.
    Blocked,
    /// Its free component has no skeleton pixel (a pocket too small to thin).
    NoSkeleton,
    /// Not in the start's free component.
    Disconnected,
}

/// Labels of the 8-connected free components (0 = blocked).
pub fn free_components(mask: &FreeMask) -> Vec<u32> {
    let (w, h) = (mask.width, mask.height);
    let mut lab = vec![0u32; w * h];
    let mut n = 0u32;
    let mut stack = Vec::new();
    for s in 0..w * h {
        if mask.cells[s] == 0 || lab[s] != 0 {
            continue;
        }
        n += 1;
        lab[s] = n;
        stack.push(s);
        while let Some(i) = stack.pop() {
            let (c, r) = ((i % w) as isize, (i / w) as isize);
            for dr in -1..=1isize {
                for dc in -1..=1isize {
                    let (cc, rr) = (c + dc, r + dr);
                    if cc < 0 || rr < 0 || cc >= w as isize || rr >= h as isize {
                        continue;
                    }
                    let j = rr as usize * w + cc as usize;
                    if mask.cells[j] != 0 && lab[j] == 0 {
                        lab[j] = n;
                        stack.push(j);
                    }
                }
            }
        }
    }
    lab
}

/// Branch pixels by eq. 11.
pub fn is_branch(skel: &[u8], w: usize, h: usize, c: usize, r: usize) -> bool {
    if skel[r * w + c] == 0 {
        return false;
    }
    let p = neighbours(skel, w, h, c, r);
    let n = neighbour_count(&p);
    transitions(&p) >= 3 && (3..=5).contains(&n)
}

/// End points: skeleton pixels with exactly one neighbour.
pub fn is_end(skel: &[u8], w: usize, h: usize, c: usize, r: usize) -> bool {
    skel[r * w + c] != 0 && neighbour_count(&neighbours(skel, w, h, c, r)) == 1
}

/// Project S, D, G (local metres) to their nearest skeleton pixels within the start's
/// free component. Errors name the point index (0 start, 1 direction, 2 goal).
pub fn project_points(
    mask: &FreeMask,
    skel: &[u8],
    labels: &[u32],
    points_m: &[[f64; 2]; 3],
) -> Result<[(usize, usize); 3], (usize, ProjectError)> {
    let w = mask.width;
    let mut comps = [0u32; 3];
    for (k, p) in points_m.iter().enumerate() {
        let (c, r) = mask.cell_of(p[0], p[1]).ok_or((k, ProjectError::Outside))?;
        let l = labels[r * w + c];
        if l == 0 {
            return Err((k, ProjectError::Blocked));
        }
        comps[k] = l;
    }
    for k in 1..3 {
        if comps[k] != comps[0] {
            return Err((k, ProjectError::Disconnected));
        }
    }
    let mut out = [(0, 0); 3];
    for (k, p) in points_m.iter().enumerate() {
        let mut best: Option<(f64, usize)> = None;
        for (i, (&s, &l)) in skel.iter().zip(labels).enumerate() {
            if s == 0 || l != comps[0] {
                continue;
            }
            let (x, y) = mask.centre_m(i % w, i / w);
            let d = (x - p[0]).powi(2) + (y - p[1]).powi(2);
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, i));
            }
        }
        let (_, i) = best.ok_or((k, ProjectError::NoSkeleton))?;
        out[k] = (i % w, i / w);
    }
    Ok(out)
}

const NONE: u32 = u32::MAX;

impl SkeletonGraph {
    /// Build the graph of `skel` (on `mask`'s grid) with S', D', G' at `defined_pixels`.
    pub fn build(mask: &FreeMask, skel: &[u8], defined_pixels: &[(usize, usize)]) -> Self {
        let (w, h) = (mask.width, mask.height);
        let mut node_of = vec![NONE; w * h];
        let mut nodes: Vec<GraphNode> = Vec::new();
        // Junctions: 8-connected clusters of branch pixels (eq. 11), together with the
        // pixels where the chain forks in the reduced adjacency (see `links`): eq. 11
        // misses some forks on staircase lines, and a fork left out of the nodes would
        // make the tracing lose a branch.
        let degree: Vec<usize> = (0..w * h)
            .map(|i| {
                if skel[i] == 0 {
                    0
                } else {
                    links(skel, w, h, i).count()
                }
            })
            .collect();
        let junction: Vec<bool> = (0..w * h)
            .map(|i| skel[i] != 0 && (is_branch(skel, w, h, i % w, i / w) || degree[i] >= 3))
            .collect();
        for s in 0..w * h {
            if !junction[s] || node_of[s] != NONE {
                continue;
            }
            let id = nodes.len() as u32;
            let mut pixels = Vec::new();
            let mut stack = vec![s];
            node_of[s] = id;
            while let Some(i) = stack.pop() {
                pixels.push((i % w, i / w));
                for j in neighbour_indices(w, h, i) {
                    if junction[j] && node_of[j] == NONE {
                        node_of[j] = id;
                        stack.push(j);
                    }
                }
            }
            pixels.sort_unstable_by_key(|&(c, r)| (r, c));
            nodes.push(GraphNode {
                kind: NodeKind::Junction,
                pos_m: mean_pos(mask, &pixels),
                pixels,
            });
        }
        // End points: one neighbour (or, on a two-pixel corner tip, one link).
        for i in 0..w * h {
            if node_of[i] == NONE
                && skel[i] != 0
                && (is_end(skel, w, h, i % w, i / w) || degree[i] == 1)
            {
                node_of[i] = nodes.len() as u32;
                let px = vec![(i % w, i / w)];
                nodes.push(GraphNode {
                    kind: NodeKind::End,
                    pos_m: mean_pos(mask, &px),
                    pixels: px,
                });
            }
        }
        let mut defined = vec![0usize; defined_pixels.len()];
        for (k, &(c, r)) in defined_pixels.iter().enumerate() {
            let i = r * w + c;
            if node_of[i] == NONE {
                node_of[i] = nodes.len() as u32;
                let px = vec![(c, r)];
                nodes.push(GraphNode {
                    kind: NodeKind::Defined,
                    pos_m: mean_pos(mask, &px),
                    pixels: px,
                });
            }
            defined[k] = node_of[i] as usize;
        }

        // Trace segments.
        let mut dead_ends = 0;
        let mut used = vec![false; w * h];
        let mut raw: Vec<(usize, usize, Vec<usize>)> = Vec::new();
        let mut direct: HashMap<(usize, usize), (usize, usize)> = HashMap::new();
        for n in 0..nodes.len() {
            for &(pc, pr) in &nodes[n].pixels.clone() {
                let p = pr * w + pc;
                for q in links(skel, w, h, p) {
                    let m = node_of[q];
                    if m != NONE {
                        let m = m as usize;
                        if m != n {
                            let key = (n.min(m), n.max(m));
                            let (a, b) = if n < m { (p, q) } else { (q, p) };
                            let d = step_len(w, a, b);
                            match direct.get(&key) {
                                Some(&(a0, b0)) if step_len(w, a0, b0) <= d => {}
                                _ => {
                                    direct.insert(key, (a, b));
                                }
                            }
                        }
                        continue;
                    }
                    if used[q] {
                        continue;
                    }
                    match walk(skel, &node_of, &mut used, w, h, n, p, q) {
                        Some((end, chain)) => raw.push((n, end, chain)),
                        None => dead_ends += 1,
                    }
                }
            }
        }
        let mut direct: Vec<_> = direct.into_iter().collect();
        direct.sort_unstable();
        for ((a, b), (pa, pb)) in direct {
            raw.push((a, b, vec![pa, pb]));
        }

        // Split loops and parallel segments so the graph is simple.
        let mut segments: Vec<Segment> = Vec::new();
        let mut pairs: HashSet<(usize, usize)> = HashSet::new();
        let mut add = |nodes: &mut Vec<GraphNode>, a: usize, b: usize, chain: &[usize]| {
            let px: Vec<(usize, usize)> = chain.iter().map(|&i| (i % w, i / w)).collect();
            let length_m = chain_length_m(mask, &px);
            let _ = nodes;
            segments.push(Segment {
                a,
                b,
                pixels: px,
                length_m,
            });
        };
        for (a, b, chain) in raw {
            let key = (a.min(b), a.max(b));
            let cuts: Vec<usize> = if a == b {
                if chain.len() < 4 {
                    continue;
                }
                vec![chain.len() / 3, 2 * chain.len() / 3]
            } else if pairs.contains(&key) {
                if chain.len() < 3 {
                    continue;
                }
                vec![chain.len() / 2]
            } else {
                vec![]
            };
            let mut prev_node = a;
            let mut prev_cut = 0usize;
            for &cut in &cuts {
                let i = chain[cut];
                let id = nodes.len();
                let px = vec![(i % w, i / w)];
                nodes.push(GraphNode {
                    kind: NodeKind::Mid,
                    pos_m: mean_pos(mask, &px),
                    pixels: px,
                });
                add(&mut nodes, prev_node, id, &chain[prev_cut..=cut]);
                pairs.insert((prev_node.min(id), prev_node.max(id)));
                prev_node = id;
                prev_cut = cut;
            }
            add(&mut nodes, prev_node, b, &chain[prev_cut..]);
            pairs.insert((prev_node.min(b), prev_node.max(b)));
        }

        SkeletonGraph {
            nodes,
            segments,
            defined,
            defined_pixels: defined_pixels.to_vec(),
            dead_ends,
        }
    }

    /// The graph the candidates are searched on: spurs (chains ending in an end point
    /// that is not S', D' or G') removed, repeatedly, and the nodes left with two
    /// segments merged into one segment, unless that would join two nodes already
    /// joined (the graph stays simple, so a node sequence still names one path). A
    /// skeleton at the DEM's own cells has a spur at every little bump of a valley
    /// side; none of them can be on a simple path between the defined points, so the
    /// candidates are the same, found on a graph a fraction of the size.
    pub fn reduced(&self) -> SkeletonGraph {
        let n = self.nodes.len();
        let mut segs: Vec<Option<Segment>> = self.segments.iter().cloned().map(Some).collect();
        let mut inc: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (i, s) in self.segments.iter().enumerate() {
            inc[s.a].push(i);
            inc[s.b].push(i);
        }
        let mut keep = vec![false; n];
        for &d in &self.defined {
            keep[d] = true;
        }
        let mut stack: Vec<usize> = (0..n).filter(|&v| !keep[v] && inc[v].len() == 1).collect();
        while let Some(v) = stack.pop() {
            if inc[v].len() != 1 {
                continue;
            }
            let e = inc[v][0];
            let s = segs[e].take().expect("alive");
            let o = if s.a == v { s.b } else { s.a };
            inc[v].clear();
            inc[o].retain(|&x| x != e);
            if !keep[o] && inc[o].len() == 1 {
                stack.push(o);
            }
        }
        for v in 0..n {
            if keep[v] || inc[v].len() != 2 {
                continue;
            }
            let (e1, e2) = (inc[v][0], inc[v][1]);
            let (s1, s2) = (
                segs[e1].as_ref().expect("alive"),
                segs[e2].as_ref().expect("alive"),
            );
            let a = if s1.a == v { s1.b } else { s1.a };
            let b = if s2.a == v { s2.b } else { s2.a };
            if a == b || a == v || b == v {
                continue;
            }
            let joined = inc[a].iter().any(|&e| {
                let s = segs[e].as_ref().expect("alive");
                (s.a == a && s.b == b) || (s.a == b && s.b == a)
            });
            if joined {
                continue;
            }
            // Chain a -> v, then v -> b.
            let mut px: Vec<(usize, usize)> = if s1.b == v {
                s1.pixels.clone()
            } else {
                s1.pixels.iter().rev().copied().collect()
            };
            if s2.a == v {
                px.extend_from_slice(&s2.pixels[1..]);
            } else {
                px.extend(s2.pixels.iter().rev().skip(1));
            }
            let seg = Segment {
                a,
                b,
                pixels: px,
                length_m: s1.length_m + s2.length_m,
            };
            segs[e1] = None;
            segs[e2] = None;
            let id = segs.len();
            segs.push(Some(seg));
            inc[v].clear();
            inc[a].retain(|&x| x != e1);
            inc[a].push(id);
            inc[b].retain(|&x| x != e2);
            inc[b].push(id);
        }
        SkeletonGraph {
            nodes: self.nodes.clone(),
            segments: segs.into_iter().flatten().collect(),
            defined: self.defined.clone(),
            defined_pixels: self.defined_pixels.clone(),
            dead_ends: self.dead_ends,
        }
    }

    /// The skeleton pixels along a node path (the segments' chains joined in order).
    pub fn path_pixels(&self, path: &[usize]) -> Vec<(usize, usize)> {
        let mut by_pair: HashMap<(usize, usize), usize> = HashMap::new();
        for (i, s) in self.segments.iter().enumerate() {
            let key = (s.a.min(s.b), s.a.max(s.b));
            match by_pair.get(&key) {
                Some(&j) if self.segments[j].length_m <= s.length_m => {}
                _ => {
                    by_pair.insert(key, i);
                }
            }
        }
        let mut out: Vec<(usize, usize)> = Vec::new();
        if let Some(&first) = path.first() {
            out.push(self.nodes[first].pixels[0]);
        }
        for e in path.windows(2) {
            let Some(&si) = by_pair.get(&(e[0].min(e[1]), e[0].max(e[1]))) else {
                continue;
            };
            let s = &self.segments[si];
            if s.a == e[0] {
                out.extend_from_slice(&s.pixels);
            } else {
                out.extend(s.pixels.iter().rev());
            }
        }
        out.dedup();
        out
    }

    /// Adjacency lists (neighbour, length in metres), sorted for determinism.
    fn adjacency(&self) -> Vec<Vec<(usize, f64)>> {
        let mut adj = vec![Vec::new(); self.nodes.len()];
        for s in &self.segments {
            adj[s.a].push((s.b, s.length_m));
            adj[s.b].push((s.a, s.length_m));
        }
        for l in &mut adj {
            l.sort_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
        }
        adj
    }

    /// Up to `k` cheapest simple node paths S' -> D' -> G' with their lengths (metres),
    /// cheapest first. Each leg uses Yen's algorithm; combinations that revisit a node
    /// are dropped. Then up to [`ONWARD_WAYS`] more: ways on from D' that none of those
    /// takes, after the shortest first leg (they may pass a node of it again).
    pub fn candidate_paths(&self, k: usize) -> Vec<(f64, Vec<usize>)> {
        let adj = self.adjacency();
        let &[s, d, g] = self.defined.as_slice() else {
            return Vec::new();
        };
        let k = k.max(1);
        let mut ban = vec![false; self.nodes.len()];
        if g != d {
            ban[g] = true;
        }
        let leg1 = yen(&adj, s, d, k, &ban);
        let mut ban = vec![false; self.nodes.len()];
        if s != d {
            ban[s] = true;
        }
        let leg2 = yen(&adj, d, g, k, &ban);
        let mut out: Vec<(f64, Vec<usize>)> = Vec::new();
        for (c1, p1) in &leg1 {
            for (c2, p2) in &leg2 {
                let mut p = p1.clone();
                p.extend_from_slice(&p2[1..]);
                let mut seen = HashSet::new();
                if p.iter().all(|n| seen.insert(*n)) {
                    out.push((c1 + c2, p));
                }
            }
        }
        if out.is_empty() {
            // D' may sit on a branch whose only way on to G' is back through S' (D close
            // behind S): no simple S' -> D' -> G' path exists. D stays a fixed control
            // point anyway, so fall back to the simple paths S' -> G'.
            out = yen(&adj, s, g, k, &vec![false; self.nodes.len()]);
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0).then_with(|| a.1.cmp(&b.1)));
        out.truncate(k);
        // Only the way on from D' shapes the curve (it leaves S straight for D). Where
        // D' lies on a loop just past the junction S' came in by, every way round the
        // loop's other side passes that junction again and no simple path takes it:
        // the first ways on from D' that no path above takes are added after the
        // shortest first leg.
        if let Some((c1, p1)) = leg1.first() {
            let from_d = |p: &[usize]| p.iter().position(|&n| n == d).map(|i| p[i..].to_vec());
            let mut taken: Vec<Vec<usize>> = out.iter().filter_map(|o| from_d(&o.1)).collect();
            let mut added = 0;
            for (c2, p2) in &leg2 {
                if added == ONWARD_WAYS {
                    break;
                }
                if !taken.contains(p2) {
                    let mut p = p1.clone();
                    p.extend_from_slice(&p2[1..]);
                    out.push((c1 + c2, p));
                    taken.push(p2.clone());
                    added += 1;
                }
            }
        }
        out
    }
}

/// Ways on from D' added to the candidates when no simple path takes them.
pub const ONWARD_WAYS: usize = 2;

fn mean_pos(mask: &FreeMask, px: &[(usize, usize)]) -> [f64; 2] {
    let mut sx = 0.0;
    let mut sy = 0.0;
    for &(c, r) in px {
        let (x, y) = mask.centre_m(c, r);
        sx += x;
        sy += y;
    }
    let n = px.len().max(1) as f64;
    [sx / n, sy / n]
}

fn chain_length_m(mask: &FreeMask, px: &[(usize, usize)]) -> f64 {
    px.windows(2)
        .map(|w| {
            let (x0, y0) = mask.centre_m(w[0].0, w[0].1);
            let (x1, y1) = mask.centre_m(w[1].0, w[1].1);
            ((x1 - x0).powi(2) + (y1 - y0).powi(2)).sqrt()
        })
        .sum()
}

fn step_len(w: usize, a: usize, b: usize) -> f64 {
    let dc = (a % w) as f64 - (b % w) as f64;
    let dr = (a / w) as f64 - (b / w) as f64;
    (dc * dc + dr * dr).sqrt()
}

fn neighbour_indices(w: usize, h: usize, i: usize) -> impl Iterator<Item = usize> {
    ordered_neighbours(w, h, i)
}

/// 8-neighbours of pixel `i`, the four edge neighbours first (so a walk along a
/// staircase visits every pixel instead of cutting its corners).
fn ordered_neighbours(w: usize, h: usize, i: usize) -> impl Iterator<Item = usize> {
    const D: [(isize, isize); 8] = [
        (0, -1),
        (1, 0),
        (0, 1),
        (-1, 0),
        (1, -1),
        (1, 1),
        (-1, 1),
        (-1, -1),
    ];
    let (c, r) = ((i % w) as isize, (i / w) as isize);
    D.into_iter().filter_map(move |(dc, dr)| {
        let (cc, rr) = (c + dc, r + dr);
        (cc >= 0 && rr >= 0 && cc < w as isize && rr < h as isize)
            .then(|| rr as usize * w + cc as usize)
    })
}

/// The reduced 8-adjacency of skeleton pixel `i`: its skeleton edge neighbours, and
/// its diagonal skeleton neighbours that are not also reachable through a shared edge
/// neighbour. On a thin line every pixel then has exactly two links, so a chain is
/// followed without choices; connectivity is the same as with full 8-adjacency.
fn links(skel: &[u8], w: usize, h: usize, i: usize) -> impl Iterator<Item = usize> + '_ {
    let (c, r) = ((i % w) as isize, (i / w) as isize);
    let on = move |dc: isize, dr: isize| -> bool {
        let (cc, rr) = (c + dc, r + dr);
        cc >= 0
            && rr >= 0
            && cc < w as isize
            && rr < h as isize
            && skel[rr as usize * w + cc as usize] != 0
    };
    const D: [(isize, isize); 8] = [
        (0, -1),
        (1, 0),
        (0, 1),
        (-1, 0),
        (1, -1),
        (1, 1),
        (-1, 1),
        (-1, -1),
    ];
    D.into_iter().filter_map(move |(dc, dr)| {
        if !on(dc, dr) {
            return None;
        }
        if dc != 0 && dr != 0 && (on(dc, 0) || on(0, dr)) {
            return None;
        }
        Some((r + dr) as usize * w + (c + dc) as usize)
    })
}

/// Follow the chain from node `n`'s pixel `p` through non-node pixel `q` until a node.
/// Non-node pixels have exactly two links, so the way on is the link that is not the
/// way back.
#[allow(clippy::too_many_arguments)]
fn walk(
    skel: &[u8],
    node_of: &[u32],
    used: &mut [bool],
    w: usize,
    h: usize,
    n: usize,
    p: usize,
    q: usize,
) -> Option<(usize, Vec<usize>)> {
    let _ = n;
    let mut chain = vec![p, q];
    used[q] = true;
    let (mut prev, mut cur) = (p, q);
    loop {
        let next = links(skel, w, h, cur).find(|&j| j != prev)?;
        chain.push(next);
        if node_of[next] != NONE {
            return Some((node_of[next] as usize, chain));
        }
        if used[next] {
            return None;
        }
        used[next] = true;
        prev = cur;
        cur = next;
    }
}

#[derive(PartialEq)]
struct Item(f64, usize);
impl Eq for Item {}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then_with(|| o.1.cmp(&self.1))
    }
}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// Dijkstra from `s` to `t` avoiding banned nodes and banned (directed) edges.
fn dijkstra(
    adj: &[Vec<(usize, f64)>],
    s: usize,
    t: usize,
    ban_node: &[bool],
    ban_edge: &HashSet<(usize, usize)>,
) -> Option<(f64, Vec<usize>)> {
    if ban_node[s] || ban_node[t] {
        return None;
    }
    let mut dist = vec![f64::INFINITY; adj.len()];
    let mut prev = vec![usize::MAX; adj.len()];
    let mut heap = BinaryHeap::new();
    dist[s] = 0.0;
    heap.push(Item(0.0, s));
    while let Some(Item(d, u)) = heap.pop() {
        if d > dist[u] {
            continue;
        }
        if u == t {
            break;
        }
        for &(v, wt) in &adj[u] {
            if ban_node[v] || ban_edge.contains(&(u, v)) {
                continue;
            }
            let nd = d + wt;
            if nd < dist[v] {
                dist[v] = nd;
                prev[v] = u;
                heap.push(Item(nd, v));
            }
        }
    }
    if !dist[t].is_finite() {
        return None;
    }
    let mut path = vec![t];
    let mut u = t;
    while u != s {
        u = prev[u];
        path.push(u);
    }
    path.reverse();
    Some((dist[t], path))
}

fn path_cost(adj: &[Vec<(usize, f64)>], p: &[usize]) -> f64 {
    p.windows(2)
        .map(|e| {
            adj[e[0]]
                .iter()
                .filter(|x| x.0 == e[1])
                .map(|x| x.1)
                .fold(f64::INFINITY, f64::min)
        })
        .sum()
}

/// Yen's k shortest simple paths from `s` to `t` (Yen 1971), deterministic tie-breaks.
pub fn yen(
    adj: &[Vec<(usize, f64)>],
    s: usize,
    t: usize,
    k: usize,
    banned: &[bool],
) -> Vec<(f64, Vec<usize>)> {
    if s == t {
        return vec![(0.0, vec![s])];
    }
    let mut a: Vec<(f64, Vec<usize>)> = Vec::new();
    let Some(first) = dijkstra(adj, s, t, banned, &HashSet::new()) else {
        return a;
    };
    a.push(first);
    let mut b: Vec<(f64, Vec<usize>)> = Vec::new();
    while a.len() < k {
        let last = a.last().expect("non-empty").1.clone();
        // The spurs of one path are independent searches: run them in parallel and
        // take their paths in spur order, as a sequential loop would.
        let spurs: Vec<Option<Vec<usize>>> = (0..last.len() - 1)
            .into_par_iter()
            .map(|i| {
                let spur = last[i];
                let root = &last[..=i];
                let mut ban_edge = HashSet::new();
                for (_, p) in &a {
                    if p.len() > i && &p[..=i] == root {
                        ban_edge.insert((p[i], p[i + 1]));
                        ban_edge.insert((p[i + 1], p[i]));
                    }
                }
                let mut ban_node = banned.to_vec();
                for &r in &root[..i] {
                    ban_node[r] = true;
                }
                dijkstra(adj, spur, t, &ban_node, &ban_edge).map(|(_, sp)| {
                    let mut p = root[..i].to_vec();
                    p.extend(sp);
                    p
                })
            })
            .collect();
        for p in spurs.into_iter().flatten() {
            if !a.iter().any(|x| x.1 == p) && !b.iter().any(|x| x.1 == p) {
                b.push((path_cost(adj, &p), p));
            }
        }
        if b.is_empty() {
            break;
        }
        let best = (0..b.len())
            .min_by(|&x, &y| b[x].0.total_cmp(&b[y].0).then_with(|| b[x].1.cmp(&b[y].1)))
            .expect("non-empty");
        a.push(b.swap_remove(best));
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    fn adj_from(edges: &[(usize, usize, f64)], n: usize) -> Vec<Vec<(usize, f64)>> {
        let mut adj = vec![Vec::new(); n];
        for &(a, b, w) in edges {
            adj[a].push((b, w));
            adj[b].push((a, w));
        }
        adj
    }

    #[test]
    fn yen_on_a_hand_made_graph() {
        // 0-1-3 (cost 2), 0-2-3 (cost 3), 0-1-2-3 (1+1.5+2 = 4.5), 0-2-1-3 (2+1.5+1 = 4.5)
        let adj = adj_from(
            &[
                (0, 1, 1.0),
                (1, 3, 1.0),
                (0, 2, 2.0),
                (2, 3, 1.0),
                (1, 2, 1.5),
            ],
            4,
        );
        let p = yen(&adj, 0, 3, 10, &[false; 4]);
        let costs: Vec<f64> = p.iter().map(|x| x.0).collect();
        assert_eq!(costs, vec![2.0, 3.0, 3.5, 4.5]);
        assert_eq!(p[0].1, vec![0, 1, 3]);
        assert_eq!(p[1].1, vec![0, 2, 3]);
        // 0-1-2-3 = 1 + 1.5 + 1 = 3.5; 0-2-1-3 = 2 + 1.5 + 1 = 4.5.
        assert_eq!(p[2].1, vec![0, 1, 2, 3]);
        assert_eq!(p[3].1, vec![0, 2, 1, 3]);
    }

    fn mask_from(rows: &[&str]) -> FreeMask {
        let h = rows.len();
        let w = rows[0].len();
        FreeMask {
            x0_m: 0.0,
            y0_m: h as f64 * 10.0,
            cell_x_m: 10.0,
            cell_y_m: 10.0,
            factor: 1,
            width: w,
            height: h,
            cells: rows
                .iter()
                .flat_map(|r| r.bytes().map(|b| (b == b'#') as u8))
                .collect(),
        }
    }

    #[test]
    fn ring_gives_two_ways_round() {
        // A one-pixel ring (already a skeleton) with S on the west and G on the east:
        // two candidate paths, north and south, distinguished by Mid nodes.
        let m = mask_from(&[
            ".........",
            "..#####..",
            ".#.....#.",
            ".#.....#.",
            ".#.....#.",
            "..#####..",
            ".........",
        ]);
        let skel = m.cells.clone();
        let lab = free_components(&m);
        let west = m.centre_m(1, 3);
        let east = m.centre_m(7, 3);
        let pts = [[west.0, west.1], [west.0, west.1 + 1.0], [east.0, east.1]];
        let px = project_points(&m, &skel, &lab, &pts).unwrap();
        assert_eq!(px, [(1, 3), (1, 3), (7, 3)]);
        let g = SkeletonGraph::build(&m, &skel, &px);
        let c = g.candidate_paths(25);
        assert_eq!(c.len(), 2, "{c:?}");
        assert!((c[0].0 - c[1].0).abs() < 1e-9);
        assert_ne!(c[0].1, c[1].1);
    }

    #[test]
    fn t_junction_is_one_branch_node() {
        // A T: the pixel where the stem meets the bar has S = 3, N = 3.
        let m = mask_from(&[".......", ".#####.", "...#...", "...#...", "......."]);
        let skel = m.cells.clone();
        assert!(is_branch(&skel, 7, 5, 3, 1));
        assert!(!is_branch(&skel, 7, 5, 2, 1));
        assert!(is_end(&skel, 7, 5, 1, 1));
        assert!(is_end(&skel, 7, 5, 3, 3));
        let lab = free_components(&m);
        let a = m.centre_m(1, 1);
        let b = m.centre_m(3, 3);
        let pts = [[a.0, a.1], [a.0, a.1], [b.0, b.1]];
        let px = project_points(&m, &skel, &lab, &pts).unwrap();
        let g = SkeletonGraph::build(&m, &skel, &px);
        let junctions = g
            .nodes
            .iter()
            .filter(|n| n.kind == NodeKind::Junction)
            .count();
        assert_eq!(junctions, 1);
        let c = g.candidate_paths(5);
        assert_eq!(c.len(), 1);
        // West end -> junction (2 cells) -> stem end (2 cells), 10 m cells.
        assert!((c[0].0 - 40.0).abs() < 1e-9, "{c:?}");
        assert_eq!(c[0].1.len(), 3);
    }

    #[test]
    fn the_way_round_a_loop_past_the_junction_s_came_in_by_is_a_candidate() {
        // S' -100- J -50- D' on a loop J - D' - E - G' - W - J (legs of 300 m): from
        // D' the loop goes on east (D' E G', 600 m) or back west (D' J W G', 650 m).
        // Only the east way makes a simple S' -> D' -> G' path (750 m); the west way
        // passes J again (100 + 50 + 50 + 600 = 800 m) and is added as a way on from D'.
        let node = |x: f64| GraphNode {
            kind: NodeKind::Junction,
            pixels: vec![(0, 0)],
            pos_m: [x, 0.0],
        };
        let seg = |a: usize, b: usize, length_m: f64| Segment {
            a,
            b,
            pixels: vec![(0, 0), (1, 0)],
            length_m,
        };
        let (s, j, d, e, w, g) = (0, 1, 2, 3, 4, 5);
        let graph = SkeletonGraph {
            nodes: (0..6).map(|i| node(i as f64)).collect(),
            segments: vec![
                seg(s, j, 100.0),
                seg(j, d, 50.0),
                seg(d, e, 300.0),
                seg(e, g, 300.0),
                seg(j, w, 300.0),
                seg(w, g, 300.0),
            ],
            defined: vec![s, d, g],
            defined_pixels: vec![(0, 0); 3],
            dead_ends: 0,
        };
        let c = graph.candidate_paths(5);
        assert_eq!(c[0], (750.0, vec![s, j, d, e, g]));
        assert!(
            c.contains(&(800.0, vec![s, j, d, j, w, g])),
            "the west way on from D' is missing: {c:?}"
        );
        // Without the onward ways there would be no other candidate at all.
        assert_eq!(c.len(), 2);
    }

    #[test]
    fn reduction_drops_spurs_and_keeps_the_two_ways_round() {
        // A ring with a spur hanging off its top and a tail to the east; S on the
        // west of the ring, G at the tail's end. The spur cannot be on any simple
        // path S -> G: it goes; both ways round the ring stay, as distinct paths.
        let m = mask_from(&[
            "....#......",
            "....#......",
            "..#####....",
            ".#.....#...",
            ".#.....####",
            ".#.....#...",
            "..#####....",
            "...........",
        ]);
        let skel = m.cells.clone();
        let lab = free_components(&m);
        let west = m.centre_m(1, 4);
        let east = m.centre_m(10, 4);
        let pts = [[west.0, west.1], [west.0, west.1], [east.0, east.1]];
        let px = project_points(&m, &skel, &lab, &pts).unwrap();
        let full = SkeletonGraph::build(&m, &skel, &px);
        let red = full.reduced();
        assert!(red.segments.len() < full.segments.len());
        // No end node other than G' keeps a segment.
        for (i, n) in red.nodes.iter().enumerate() {
            let deg = red.segments.iter().filter(|s| s.a == i || s.b == i).count();
            if n.kind == NodeKind::End && !red.defined.contains(&i) {
                assert_eq!(deg, 0, "spur end {i} kept");
            }
        }
        let a = full.candidate_paths(10);
        let b = red.candidate_paths(10);
        assert_eq!(b.len(), 2, "{b:?}");
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert!((x.0 - y.0).abs() < 1e-9);
        }
        // The pixels of a reduced path run from S' to G' without gaps (8-adjacent or
        // within one junction).
        let px_path = red.path_pixels(&b[0].1);
        assert_eq!(px_path[0], px[0]);
        assert_eq!(*px_path.last().unwrap(), px[2]);
        for w in px_path.windows(2) {
            let d = (w[0].0 as isize - w[1].0 as isize)
                .abs()
                .max((w[0].1 as isize - w[1].1 as isize).abs());
            assert!(d <= 2, "{w:?}");
        }
    }

    #[test]
    fn projection_errors_name_the_point() {
        let m = mask_from(&["##..##", "##..##"]);
        let skel = vec![1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0];
        let lab = free_components(&m);
        let a = m.centre_m(0, 0);
        let b = m.centre_m(5, 0);
        let blocked = m.centre_m(2, 0);
        let pts = [[a.0, a.1], [a.0, a.1], [b.0, b.1]];
        assert_eq!(
            project_points(&m, &skel, &lab, &pts),
            Err((2, ProjectError::Disconnected))
        );
        let pts = [[a.0, a.1], [blocked.0, blocked.1], [a.0, a.1]];
        assert_eq!(
            project_points(&m, &skel, &lab, &pts),
            Err((1, ProjectError::Blocked))
        );
        let pts = [[-5.0, 5.0], [a.0, a.1], [a.0, a.1]];
        assert_eq!(
            project_points(&m, &skel, &lab, &pts),
            Err((0, ProjectError::Outside))
        );
    }
}
