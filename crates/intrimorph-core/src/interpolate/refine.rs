//! `intrinsic --refine K`: K Gauss–Newton steps that pull the in-between
//! towards the interpolated intrinsic parameters themselves (docs/design.md §4.8).
//!
//! Energy, over the edges of the mesh (polygons fanned into triangles for
//! this purpose; the diagonals count as edges with lerped lengths and lerped
//! dihedral angles, ≈ 0, which keeps the polygons flat):
//!
//! `E(x) = Σ_e ((|x_v − x_u| − l̃_e(t)) / l̃_e(t))² + w² Σ_e wrap(θ_e(x) − l_e(t))²`
//!
//! — relative length errors (what the quality metric measures) and the
//! dihedral errors with weight w = [`DIHEDRAL_WEIGHT`]: with weight 1 the
//! residuals of sliver triangles, whose dihedral angles are ill-conditioned,
//! dominate and the steps stall; the dihedral term is there to keep each
//! fold on its side, the lengths do the shaping.
//!
//! Each step solves `(H + λ D) δ = −Jᵀr`, where H is JᵀJ with the coupling of
//! the far vertices of each edge's dihedral residual lumped onto their
//! diagonal blocks (see [`PAIRS`]: H ≥ JᵀJ, so H is positive definite with
//! the mesh's edge graph as its pattern, and it factors in 40 % of the time
//! of JᵀJ), with *isotropic per-vertex* damping — D's 3 × 3 block of a
//! vertex is the mean of its H block's diagonal times the identity — so that
//! the step turns with the shape (per-axis damping would break rotation
//! invariance), then halves the step until the energy decreases. Being an
//! upper bound, H needs little damping (λ = 1e-6; measured on cheburashka 01
//! at t = 0.5, 1e-3 left 0.107 % edge error after 4 steps, 1e-6 0.090 %).
//! The pattern is fixed: its symbolic Cholesky factorisation is done once in
//! the plan, each factorisation only computes the values (faer's supernodal
//! LLᵀ). Every quantity is intrinsic or relative, so the step is label free
//! and commutes with rigid motions.
//!
//! With a target volume, every trial point is moved back onto it along
//! `H⁻¹ ∇V` (exactly: [`super::volume`]'s cubic), the direction in which the
//! steps' quadratic model grows least for a change of volume, so that the
//! steps minimise the energy on the target volume (to first order, the
//! Lagrange step of the constrained problem). H⁻¹ ∇V costs one
//! back-substitution per step, made only when a trial leaves the band. The energy is then robust (see [`ROBUST_SCALE`]): the least squares
//! optimum on the target volume spreads the volume's change over every edge,
//! and most of the edges were nearly exact (on cheburashka 04 at t = 0.5 the
//! mean edge error went from 0.065 % to 0.080 %, after 16 steps from 0.047 %
//! to 0.063 %: the optimum's own cost, not the steps').

use super::fold_weight;
use super::volume::{Target, VolumeCorrection};
#[cfg(test)]
use super::MorphPair;
use crate::geometry::angle::angle_difference;
use crate::geometry::dihedral_angle_with_gradient;
use crate::geometry::vector::{norm, scale, sub, Vec3};
use crate::mesh::{triangulate_faces, Connectivity, EdgeId, HalfedgeId};
use crate::parameters::{MorphSequence, ScalarPath, Scale};
use crate::solve::cholesky::{fill_reducing_slots, SparseCholesky};
use dyn_stack::{MemBuffer, MemStack};
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMat, Triplet};
use faer::Mat;
use std::collections::HashMap;
use std::sync::Arc;

/// Weight of the dihedral residuals against the relative length residuals.
pub const DIHEDRAL_WEIGHT: f64 = 0.1;
/// Levenberg–Marquardt damping, relative to each vertex's own curvature.
const DAMPING: f64 = 1e-6;
/// Steps taken with one factorisation before the matrix is refactored.
const STEPS_PER_FACTORISATION: usize = 4;
/// Step halvings tried before a step is given up.
const HALVINGS: usize = 4;
/// With a target volume, each length residual r is weighted by
/// `1 / (1 + |r⁰| / (ROBUST_SCALE · mean |r⁰|))`, r⁰ the residuals where the
/// steps start (fixed for the frame, so the energy the line search compares
/// is one function): the least squares of an L1-like loss, which lets the
/// volume's change go where the lengths are off already instead of spreading
/// it over the nearly exact edges. Measured with the dihedral factor 0.7
/// (`--refine 4`, mean edge error in % at t = .25/.5/.75, dihedral error in
/// rad at t = 0.5): on cheburashka 04 scale 3 gives 0.047/0.066/0.046 and
/// 0.0046, 10 0.044/0.066/0.045 and 0.0051 (without a volume 0.047/0.065/
/// 0.053 and 0.0040); on spot's common mesh of its quads and triangles
/// scale 3 0.208/0.290/0.267, 10 0.185/0.283/0.164 (without 0.177/0.273/
/// 0.179): only 10 keeps both within 10 % of the free steps' edge error.
const ROBUST_SCALE: f64 = 10.0;
/// With a target volume, the dihedral residuals' weight is this fraction of
/// [`DIHEDRAL_WEIGHT`]: the volume changes mostly by bending (on cheburashka
/// 04 the edges shrink by only 0.03 % on average for a 0.8 % change of
/// volume), and the dihedral term is there to keep each fold on its side.
/// Measured on cheburashka 04 at t = 0.5 with robust scale 3: factor 1
/// gives a mean edge error of 0.083 % and a dihedral error of 0.0040 rad,
/// 0.85 0.075 % and 0.0042, 0.7 0.066 % and 0.0046.
const VOLUME_BEND_FACTOR: f64 = 0.7;

/// Where one 3 × 3 block of the lower triangle sits in the values array:
/// the position of its first row in each of its three columns (the rows of
/// a column are consecutive).
type BlockColumns = [u32; 3];

pub(super) struct Refinement {
    iterations: usize,
    /// Per edge of the triangulation: u, v (the edge), p, q (the far
    /// vertices of the triangles on its left and right).
    ends: Vec<[u32; 4]>,
    /// Per edge of the triangulation, its target length and dihedral angle
    /// along the keys.
    length: ScalarPath,
    bend: ScalarPath,
    /// Per edge, the dihedral residual's weight.
    bend_weight: Vec<f64>,
    /// Per edge, the blocks of the pairs (u,v), (u,p), (u,q), (v,p), (v,q),
    /// (p,q), and per vertex its diagonal block.
    pair_blocks: Vec<[u32; 5]>,
    blocks: Vec<BlockColumns>,
    diagonal: Vec<BlockColumns>,
    /// Each vertex's place in the system: the fill-reducing order is built
    /// into the pattern, so the factorisation never permutes per frame.
    slot: Vec<u32>,
    pattern: SymbolicSparseColMat<usize>,
    cholesky: SparseCholesky,
}

/// One evaluation's memory for [`Refinement::run`].
pub(super) struct RefineScratch {
    values: Vec<f64>,
    factor: Vec<f64>,
    rhs: Mat<f64>,
    trial: Vec<Vec3>,
    /// Jᵀr at the trial point: an accepted trial's is the next step's.
    trial_gradient: Mat<f64>,
    /// Per vertex: the volume's gradient and H⁻¹ of it (with its column for
    /// the solve), the direction back onto the target volume.
    volume_gradient: Vec<Vec3>,
    volume_direction: Vec<Vec3>,
    volume_rhs: Mat<f64>,
    /// Per edge, the square root of its length residual's robust weight
    /// (with a target volume only).
    robust: Vec<f64>,
    stack: MemBuffer,
}

/// The vertex pairs of an edge's residuals that the normal matrix couples:
/// the edge (u, v) and its two triangles' sides. The far vertices p and q
/// are not neighbours; their block of the dihedral term, `g_p g_qᵀ`, is
/// left out and their diagonal blocks take `(1 + a) g_p g_pᵀ` and
/// `(1 + 1/a) g_q g_qᵀ` instead of `g_p g_pᵀ`, `g_q g_qᵀ`, with
/// a = |g_q| / |g_p| (the tightest such split: what is added over the full
/// 2 × 2 block is `(√a g_p − g_q/√a)(√a g_p − g_q/√a)ᵀ` ≥ 0), so the matrix
/// stays positive definite and bounds the true one from above. Its pattern is then the mesh's edge graph: on cheburashka (6.7 k
/// vertices) 1.6 M entries in the factor instead of 3.5 M, 18 ms to factor
/// instead of 50.
const PAIRS: [(usize, usize); 5] = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3)];

impl Refinement {
    #[cfg(test)]
    pub(super) fn new(pair: &MorphPair, iterations: usize) -> Refinement {
        Refinement::through(&MorphSequence::of_pair(pair), iterations)
    }

    /// The refinement towards the parameters through every key of
    /// `sequence` (two keys: the pair's).
    pub(super) fn through(sequence: &MorphSequence, iterations: usize) -> Refinement {
        let c = sequence.connectivity();
        let keys = sequence.keys();
        let triangulated: Arc<Connectivity> =
            if (0..c.face_count()).all(|f| c.face_degree(crate::mesh::FaceId::new(f)) == 3) {
                c.clone()
            } else {
                let split = vec![true; c.face_count()];
                let t = triangulate_faces(c, keys[0].positions(), &split);
                Arc::new(
                    Connectivity::from_csr(c.vertex_count(), &t.face_offsets, &t.face_vertices)
                        .expect("a triangulation of a valid mesh is valid"),
                )
            };
        let t = &*triangulated;
        // On the pair's own triangles the keys' dihedral angles are their
        // own: under a general correspondence those of collapsed faces are
        // approximated (docs/design.md §4.5), not measured from a sliver.
        let own = Arc::ptr_eq(&triangulated, c);
        let mut ends = Vec::with_capacity(t.edge_count());
        let mut lengths = vec![Vec::with_capacity(t.edge_count()); keys.len()];
        let mut bends = vec![Vec::with_capacity(t.edge_count()); keys.len()];
        for e in 0..t.edge_count() {
            let h = t.edge_halfedge(EdgeId::new(e));
            let far = |h: HalfedgeId| t.target(t.next(h)).0;
            let ids = [t.origin(h).0, t.target(h).0, far(h), far(t.twin(h))];
            let length = |x: &[Vec3]| norm(sub(x[ids[1] as usize], x[ids[0] as usize]));
            let bend = |x: &[Vec3]| {
                let [u, v, p, q] = ids.map(|i| x[i as usize]);
                dihedral_angle_with_gradient(u, v, p, q).0
            };
            for (j, key) in keys.iter().enumerate() {
                lengths[j].push(length(key.positions()));
                bends[j].push(if own {
                    key.dihedral_angles()[e]
                } else {
                    bend(key.positions())
                });
            }
            ends.push(ids);
        }
        let times = sequence.times();
        let length = ScalarPath::through(times, &lengths, Scale::Logarithmic);
        let bends: Vec<&[f64]> = bends.iter().map(Vec::as_slice).collect();
        let bend = ScalarPath::through_angles(times, &bends);
        let slot = {
            let mut pairs: Vec<(u32, u32)> = ends
                .iter()
                .flat_map(|ids| PAIRS.map(|(i, j)| (ids[i].max(ids[j]), ids[i].min(ids[j]))))
                .filter(|(x, y)| x != y)
                .collect();
            pairs.sort_unstable();
            pairs.dedup();
            // Numbering the unknowns `3 · place + axis` keeps a vertex's
            // coordinates together: the factor's supernodes are ≥ 3 wide.
            fill_reducing_slots(c.vertex_count(), &pairs)
        };
        // The block pattern: one block per distinct vertex pair, lower
        // triangle, in slot numbering.
        let mut block_of: HashMap<(u32, u32), u32> = HashMap::new();
        let mut block_pairs: Vec<(u32, u32)> = Vec::new();
        let pair_blocks: Vec<[u32; 5]> = ends
            .iter()
            .map(|ids| {
                PAIRS.map(|(i, j)| {
                    let (x, y) = (slot[ids[i] as usize], slot[ids[j] as usize]);
                    let key = (x.max(y), x.min(y));
                    *block_of.entry(key).or_insert_with(|| {
                        block_pairs.push(key);
                        (block_pairs.len() - 1) as u32
                    })
                })
            })
            .collect();
        let n = 3 * c.vertex_count();
        let mut triplets = Vec::with_capacity(6 * c.vertex_count() + 9 * block_pairs.len());
        for v in 0..c.vertex_count() {
            for b in 0..3 {
                for a in b..3 {
                    triplets.push(Triplet::new(3 * v + a, 3 * v + b, 0.0));
                }
            }
        }
        for &(hi, lo) in &block_pairs {
            for b in 0..3 {
                for a in 0..3 {
                    triplets.push(Triplet::new(3 * hi as usize + a, 3 * lo as usize + b, 0.0));
                }
            }
        }
        let matrix = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
            .expect("a valid sparse pattern");
        let pattern = matrix.symbolic().to_owned().expect("pattern memory");
        let position = |row: usize, col: usize| -> u32 {
            let start = pattern.col_ptr()[col];
            let rows = &pattern.row_idx()[start..pattern.col_ptr()[col + 1]];
            (start + rows.binary_search(&row).expect("an entry of the pattern")) as u32
        };
        let blocks = block_pairs
            .iter()
            .map(|&(hi, lo)| [0, 1, 2].map(|b| position(3 * hi as usize, 3 * lo as usize + b)))
            .collect();
        let diagonal = slot
            .iter()
            .map(|&r| [0, 1, 2].map(|b| position(3 * r as usize + b, 3 * r as usize + b)))
            .collect();
        let cholesky = SparseCholesky::presorted(&matrix);
        Refinement {
            iterations,
            ends,
            bend_weight: bend
                .variation()
                .iter()
                .map(|&d| DIHEDRAL_WEIGHT * fold_weight(d))
                .collect(),
            length,
            bend,
            pair_blocks,
            blocks,
            diagonal,
            slot,
            pattern,
            cholesky,
        }
    }

    pub(super) fn scratch(&self) -> RefineScratch {
        let n = self.pattern.nrows();
        let stack = MemBuffer::new(self.cholesky.scratch());
        RefineScratch {
            values: vec![0.0; self.pattern.row_idx().len()],
            factor: vec![0.0; self.cholesky.factor_len()],
            rhs: Mat::zeros(n, 1),
            trial: vec![[0.0; 3]; n / 3],
            trial_gradient: Mat::zeros(n, 1),
            volume_gradient: vec![[0.0; 3]; n / 3],
            volume_direction: vec![[0.0; 3]; n / 3],
            volume_rhs: Mat::zeros(n, 1),
            robust: vec![1.0; self.ends.len()],
            stack,
        }
    }

    /// The energy at `x` and t; with `gradient`, also Jᵀr into it, and with
    /// `matrix`, also JᵀJ (lower triangle, in the pattern's order). With
    /// `robust` (the square roots of the length residuals' weights), the
    /// energy of a frame on a target volume.
    fn energy(
        &self,
        t: f64,
        x: &[Vec3],
        mut gradient: Option<&mut Mat<f64>>,
        mut matrix: Option<&mut [f64]>,
        robust: Option<&[f64]>,
    ) -> f64 {
        let bend_factor = if robust.is_some() {
            VOLUME_BEND_FACTOR
        } else {
            1.0
        };
        if let Some(g) = gradient.as_mut() {
            for i in 0..g.nrows() {
                g[(i, 0)] = 0.0;
            }
        }
        if let Some(values) = matrix.as_mut() {
            values.fill(0.0);
        }
        let mut energy = 0.0;
        let (lengths, bends) = (self.length.at(t), self.bend.at(t));
        for (e, ids) in self.ends.iter().enumerate() {
            let [u, v, p, q] = ids.map(|i| x[i as usize]);
            let target = lengths.value(e);
            let d = sub(v, u);
            let length = norm(d);
            let weight = robust.map_or(1.0, |r| r[e]);
            let r_length = weight * (length - target) / target;
            let (angle, g) = dihedral_angle_with_gradient(u, v, p, q);
            let w = bend_factor * self.bend_weight[e];
            let r_bend = w * angle_difference(bends.value(e), angle);
            energy += r_length * r_length + r_bend * r_bend;
            if gradient.is_none() && matrix.is_none() {
                continue;
            }
            let along = if length > 0.0 {
                scale(d, weight / (length * target))
            } else {
                [0.0; 3]
            };
            // Jacobian rows of this edge's two residuals, by its four vertices.
            let rows = [
                ([scale(along, -1.0), along, [0.0; 3], [0.0; 3]], r_length),
                (g.map(|gi| scale(gi, w)), r_bend),
            ];
            if let Some(gradient) = gradient.as_mut() {
                for (row, r) in &rows {
                    for (i, gi) in row.iter().enumerate() {
                        let base = 3 * self.slot[ids[i] as usize] as usize;
                        for a in 0..3 {
                            gradient[(base + a, 0)] += gi[a] * r;
                        }
                    }
                }
            }
            let Some(values) = matrix.as_mut() else {
                continue;
            };
            // The bend row's far vertices: their coupling lumped (PAIRS), with
            // the tightest split, a = |g_q| / |g_p|.
            let (np, nq) = (norm(rows[1].0[2]), norm(rows[1].0[3]));
            let ratio = if np > 0.0 && nq > 0.0 { nq / np } else { 1.0 };
            for (k, (row, _)) in rows.iter().enumerate() {
                for (i, gi) in row.iter().enumerate() {
                    let diagonal = &self.diagonal[ids[i] as usize];
                    let lump = match (k, i) {
                        (1, 2) => 1.0 + ratio,
                        (1, 3) => 1.0 + 1.0 / ratio,
                        _ => 1.0,
                    };
                    for b in 0..3 {
                        for a in b..3 {
                            values[diagonal[b] as usize + a - b] += lump * gi[a] * gi[b];
                        }
                    }
                }
                let slots = ids.map(|v| self.slot[v as usize]);
                for (k, &(i, j)) in PAIRS.iter().enumerate() {
                    let (hi, lo) = if slots[i] > slots[j] { (i, j) } else { (j, i) };
                    if slots[hi] == slots[lo] {
                        continue;
                    }
                    let block = &self.blocks[self.pair_blocks[e][k] as usize];
                    for b in 0..3 {
                        for a in 0..3 {
                            values[block[b] as usize + a] += row[hi][a] * row[lo][b];
                        }
                    }
                }
            }
        }
        energy
    }

    /// Factors `JᵀJ + λ D` at `x` into the scratch, leaving Jᵀr in its
    /// right-hand side; the energy at `x`, or `None` if the matrix is not
    /// positive definite (then nothing is refined).
    fn factor(&self, t: f64, x: &[Vec3], s: &mut RefineScratch, robust: bool) -> Option<f64> {
        let weights = robust.then_some(&s.robust[..]);
        let energy = self.energy(t, x, Some(&mut s.rhs), Some(&mut s.values), weights);
        let curvature = |d: &BlockColumns, values: &[f64]| {
            (0..3).map(|b| values[d[b] as usize]).sum::<f64>() / 3.0
        };
        let floor = 1e-12
            * self
                .diagonal
                .iter()
                .map(|d| curvature(d, &s.values))
                .sum::<f64>()
            / self.diagonal.len().max(1) as f64;
        for d in &self.diagonal {
            let add = DAMPING * curvature(d, &s.values) + floor;
            for &position in d {
                s.values[position as usize] += add;
            }
        }
        let matrix = SparseColMatRef::new(self.pattern.as_ref(), &s.values);
        self.cholesky
            .factorize(&mut s.factor, matrix, MemStack::new(&mut s.stack))
            .then_some(energy)
    }

    /// The robust weights' square roots at the start `x` into the scratch
    /// (see [`ROBUST_SCALE`]; all 1 where every residual is 0).
    fn robust_weights(&self, t: f64, x: &[Vec3], s: &mut RefineScratch) {
        let mut total = 0.0;
        let lengths = self.length.at(t);
        for (e, (weight, ids)) in s.robust.iter_mut().zip(&self.ends).enumerate() {
            let target = lengths.value(e);
            let length = norm(sub(x[ids[1] as usize], x[ids[0] as usize]));
            *weight = ((length - target) / target).abs();
            total += *weight;
        }
        let scale = ROBUST_SCALE * total / self.ends.len().max(1) as f64;
        for weight in &mut s.robust {
            let robust = (scale / (*weight + scale)).sqrt();
            *weight = if robust.is_finite() { robust } else { 1.0 };
        }
    }

    /// The direction back onto the target volume from `x`, with the
    /// current factor, into the scratch.
    fn volume_direction(&self, x: &[Vec3], s: &mut RefineScratch, correction: &VolumeCorrection) {
        correction.gradient(x, &mut s.volume_gradient);
        for (g, &r) in s.volume_gradient.iter().zip(&self.slot) {
            for (a, &value) in g.iter().enumerate() {
                s.volume_rhs[(3 * r as usize + a, 0)] = value;
            }
        }
        self.cholesky.solve_in_place(
            &s.factor,
            s.volume_rhs.as_mut(),
            MemStack::new(&mut s.stack),
        );
        for (d, &r) in s.volume_direction.iter_mut().zip(&self.slot) {
            *d = [0, 1, 2].map(|a| s.volume_rhs[(3 * r as usize + a, 0)]);
        }
    }

    /// `iterations` damped Gauss–Newton steps from `x`, in place; with
    /// `volume` (the correction and its target), each step is taken on the
    /// target volume, from an `x` already on it. The normal
    /// matrix is assembled and factored at the first iterate only and reused
    /// by the later steps (the chord form of Gauss–Newton): one factorisation
    /// per frame, each step a gradient, a back-substitution and a line search.
    pub(super) fn run(
        &self,
        t: f64,
        s: &mut RefineScratch,
        x: &mut [Vec3],
        volume: Option<(&VolumeCorrection, Target)>,
    ) {
        let robust = volume.is_some();
        if robust {
            self.robust_weights(t, x, s);
        }
        let Some(mut energy) = self.factor(t, x, s, robust) else {
            return;
        };
        let mut fresh = true;
        let mut direction_fresh = false;
        let mut since_factorisation = 0;
        let mut k = 0;
        while k < self.iterations {
            if since_factorisation == STEPS_PER_FACTORISATION && !fresh {
                match self.factor(t, x, s, robust) {
                    Some(e) => energy = e,
                    None => return,
                }
                direction_fresh = false;
                (fresh, since_factorisation) = (true, 0);
            }
            self.cholesky
                .solve_in_place(&s.factor, s.rhs.as_mut(), MemStack::new(&mut s.stack));
            let mut step = 1.0;
            let mut accepted = false;
            for _ in 0..=HALVINGS {
                for ((p, y), &r) in x.iter().zip(s.trial.iter_mut()).zip(&self.slot) {
                    let delta = [0, 1, 2].map(|a| s.rhs[(3 * r as usize + a, 0)]);
                    *y = sub(*p, scale(delta, step));
                }
                if let Some((correction, target)) = volume {
                    // The direction is made when a step's first trial leaves
                    // the band (most frames never need it).
                    if !correction.holds(&s.trial, target) {
                        if !direction_fresh {
                            self.volume_direction(x, s, correction);
                            direction_fresh = true;
                        }
                        // A trial too far for the projection (its cubic's
                        // root out of Newton's reach) is not on the target:
                        // a shorter one is.
                        if !correction.step_to(&mut s.trial, &s.volume_direction, target) {
                            step *= 0.5;
                            continue;
                        }
                    }
                }
                // The first trial is nearly always taken: its gradient comes
                // with its energy, for the next step.
                let weights = robust.then_some(&s.robust[..]);
                let trial_energy =
                    self.energy(t, &s.trial, Some(&mut s.trial_gradient), None, weights);
                if trial_energy < energy {
                    energy = trial_energy;
                    accepted = true;
                    break;
                }
                step *= 0.5;
            }
            if !accepted {
                if fresh {
                    return;
                }
                // A stale matrix's step failed: refactor here and retry.
                match self.factor(t, x, s, robust) {
                    Some(e) => energy = e,
                    None => return,
                }
                direction_fresh = false;
                (fresh, since_factorisation) = (true, 0);
                continue;
            }
            x.copy_from_slice(&s.trial);
            std::mem::swap(&mut s.rhs, &mut s.trial_gradient);
            // The next step projects along H⁻¹∇V at its own start: along the
            // last one's, a stale factor's step failed on the grown capsule
            // and cost a refactorisation (13.7 instead of 8.5 ms per frame).
            direction_fresh = false;
            fresh = false;
            since_factorisation += 1;
            k += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;
    use crate::test_meshes::sphere;

    /// A bumpy sphere and a stretched, bumpier one on its connectivity.
    fn pair() -> MorphPair {
        let (c, x) = sphere(6, 9, 0.04);
        let (_, y) = sphere(6, 9, 0.1);
        let c = Arc::new(c);
        let stretched = y.iter().map(|p| [1.3 * p[0], 0.8 * p[1], p[2]]).collect();
        let mesh =
            |positions| Arc::new(Mesh::with_connectivity(c.clone(), positions).expect("a sphere"));
        MorphPair::new(mesh(x), mesh(stretched)).expect("one connectivity")
    }

    /// The linear path at t, moved off it a little so that every residual
    /// is non-zero.
    fn start(pair: &MorphPair, t: f64) -> Vec<Vec3> {
        let (a, b) = (pair.a.positions(), pair.b.positions());
        a.iter()
            .zip(b)
            .enumerate()
            .map(|(v, (p, q))| {
                let wobble = 0.02 * ((7 * v) % 5) as f64 - 0.04;
                std::array::from_fn(|i| p[i] + t * (q[i] - p[i]) + wobble * (i as f64 - 1.0))
            })
            .collect()
    }

    #[test]
    fn the_ends_have_no_energy() {
        let pair = pair();
        let refinement = Refinement::new(&pair, 1);
        assert!(refinement.energy(0.0, pair.a.positions(), None, None, None) < 1e-24);
        assert!(refinement.energy(1.0, pair.b.positions(), None, None, None) < 1e-24);
        assert!(refinement.energy(0.5, pair.a.positions(), None, None, None) > 1e-3);
    }

    /// Jᵀr is half the energy's gradient (E = Σ r²): compared with central
    /// differences on every coordinate of a few vertices, for the plain
    /// energy and the robust one of a target volume.
    #[test]
    fn the_gradient_is_half_the_energys_derivative() {
        let pair = pair();
        let refinement = Refinement::new(&pair, 1);
        let t = 0.4;
        let x = start(&pair, t);
        let mut s = refinement.scratch();
        refinement.robust_weights(t, &x, &mut s);
        assert!(s.robust.iter().all(|&w| w > 0.0 && w <= 1.0));
        assert!(s.robust.iter().any(|&w| w < 0.9), "the weights differ");
        for weights in [None, Some(&s.robust[..])] {
            let mut gradient = Mat::zeros(3 * x.len(), 1);
            refinement.energy(t, &x, Some(&mut gradient), None, weights);
            let h = 1e-6;
            for v in [0, 7, 23, x.len() - 1] {
                for axis in 0..3 {
                    let moved = |sign: f64| {
                        let mut y = x.clone();
                        y[v][axis] += sign * h;
                        refinement.energy(t, &y, None, None, weights)
                    };
                    let numeric = (moved(1.0) - moved(-1.0)) / (2.0 * h);
                    let analytic = 2.0 * gradient[(3 * refinement.slot[v] as usize + axis, 0)];
                    assert!(
                        (numeric - analytic).abs() <= 1e-6 * analytic.abs().max(1.0),
                        "vertex {v} axis {axis}: {numeric} against {analytic}"
                    );
                }
            }
        }
    }

    /// Where every length is exact (A at t = 0) the robust weights are all
    /// 1, not 0 / 0.
    #[test]
    fn exact_lengths_have_unit_weights() {
        let pair = pair();
        let refinement = Refinement::new(&pair, 1);
        let mut s = refinement.scratch();
        refinement.robust_weights(0.0, pair.a.positions(), &mut s);
        assert!(s.robust.iter().all(|&w| w == 1.0));
    }

    /// Every accepted step lowers the energy, so more steps never give more
    /// energy, and the first step already gives less.
    #[test]
    fn the_energy_decreases_with_every_step() {
        let pair = pair();
        for t in [0.3, 0.5, 0.8] {
            let x = start(&pair, t);
            let mut previous = Refinement::new(&pair, 1).energy(t, &x, None, None, None);
            let initial = previous;
            for iterations in 1..=6 {
                let refinement = Refinement::new(&pair, iterations);
                let mut s = refinement.scratch();
                let mut y = x.clone();
                refinement.run(t, &mut s, &mut y, None);
                let energy = refinement.energy(t, &y, None, None, None);
                assert!(
                    energy <= previous,
                    "t = {t}, {iterations} steps: {energy} > {previous}"
                );
                previous = energy;
            }
            assert!(previous < 0.5 * initial, "t = {t}: {initial} -> {previous}");
        }
    }

    /// The lumped normal matrix bounds JᵀJ from above: for any direction d,
    /// dᵀ H d ≥ |J d|². At A and t = 0 every residual is 0, so there the
    /// energy's second difference along d is exactly 2 |J d|² (to O(h²)).
    #[test]
    fn the_lumped_matrix_bounds_the_gauss_newton_matrix() {
        let pair = pair();
        let refinement = Refinement::new(&pair, 1);
        let t = 0.0;
        let x = pair.a.positions().to_vec();
        let mut s = refinement.scratch();
        refinement.energy(t, &x, Some(&mut s.rhs), Some(&mut s.values), None);
        let matrix = SparseColMatRef::new(refinement.pattern.as_ref(), &s.values);
        for seed in 0..4u64 {
            let d: Vec<f64> = (0..3 * x.len())
                .map(|i| (((i as u64 + 1) * (seed + 3) * 2654435761) % 1000) as f64 / 500.0 - 1.0)
                .collect();
            // dᵀ H d from the lower triangle.
            let mut quadratic = 0.0;
            for col in 0..matrix.ncols() {
                let rows = matrix.row_idx_of_col_raw(col);
                let values = matrix.val_of_col(col);
                for (&row, &value) in rows.iter().zip(values) {
                    let both = if row == col { 1.0 } else { 2.0 };
                    quadratic += both * value * d[row] * d[col];
                }
            }
            let h = 1e-5;
            let moved = |sign: f64| {
                let y: Vec<Vec3> = x
                    .iter()
                    .enumerate()
                    .map(|(v, p)| {
                        let r = 3 * refinement.slot[v] as usize;
                        [0, 1, 2].map(|a| p[a] + sign * h * d[r + a])
                    })
                    .collect();
                refinement.energy(t, &y, None, None, None)
            };
            let jd_squared = (moved(1.0) + moved(-1.0)) / (2.0 * h * h);
            assert!(jd_squared > 0.0, "direction {seed} moves the residuals");
            assert!(
                quadratic >= jd_squared * (1.0 - 1e-6),
                "direction {seed}: dᵀHd = {quadratic} < |Jd|² = {jd_squared}"
            );
            // The lumping adds only the far vertices' split: within a few times.
            assert!(
                quadratic <= 4.0 * jd_squared,
                "direction {seed}: dᵀHd = {quadratic}, |Jd|² = {jd_squared}"
            );
        }
    }
}
