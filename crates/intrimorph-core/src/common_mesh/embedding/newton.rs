//! The improvement's Newton-like steps (docs/different-connectivity.md
//! §1.4): the start balanced once, the plan of its triangulation made once,
//! then steps that allocate nothing, so that several starts can be stepped
//! side by side (§1.5).

use super::*;

/// One start's improvement under way: its points (unit, bijective), their
/// energy, and the Newton plan of its triangulation — the proxy's pattern,
/// its symbolic factorisation and every buffer a step needs — made once, so
/// that a step allocates nothing and starts can be stepped side by side
/// (docs/different-connectivity.md §1.5).
pub(crate) struct Improving {
    embedding: SphereEmbedding,
    references: Vec<Reference>,
    energy_before: f64,
    energy: f64,
    /// Each step's relative energy decrease, in order.
    decreases: Vec<f64>,
    /// No further step: stalled, or no step kept the predicate.
    finished: bool,
    plan: Option<NewtonPlan>,
}

impl Improving {
    /// The start `embedding` (any positive lengths), balanced by the Möbius
    /// dilation of least energy; its vertices eliminated in the order
    /// `slot` (each vertex's place, [`vertex_order`]) or in one of its own.
    pub(crate) fn new(
        mut embedding: SphereEmbedding,
        reference: &[Vec3],
        slot: Option<&[u32]>,
    ) -> Improving {
        let references = references(&embedding, reference);
        let unit: Vec<Vec3> = embedding.points.iter().map(|&p| normalize(p)).collect();
        let triangles = &embedding.triangles;
        let energy_before = total_energy(&unit, triangles, &references);
        let x = balanced(&unit, triangles, &references, embedding.steiner as usize);
        let energy = total_energy(&x, triangles, &references);
        let plan = NewtonPlan::new(x.len(), triangles, slot);
        embedding.points = x;
        Improving {
            embedding,
            references,
            energy_before,
            energy,
            decreases: Vec::new(),
            finished: plan.is_none(),
            plan,
        }
    }

    pub(crate) fn energy(&self) -> f64 {
        self.energy
    }

    pub(crate) fn steps(&self) -> usize {
        self.decreases.len()
    }

    pub(crate) fn finished(&self) -> bool {
        self.finished
    }

    /// The largest relative energy decrease of a step after the first (the
    /// first one also undoes the start's crowding, so it says little about
    /// the pace that follows).
    pub(crate) fn fastest_decrease(&self) -> Option<f64> {
        self.decreases.iter().skip(1).copied().reduce(f64::max)
    }

    /// One Newton-like step, halved until the energy decreases and the
    /// validity predicate holds; whether one was taken. A step whose
    /// relative decrease is below [`STALLED`] is the last.
    pub(crate) fn step(&mut self) -> bool {
        if self.finished {
            return false;
        }
        let plan = self.plan.as_mut().expect("a plan while not finished");
        let x = &mut self.embedding.points;
        match plan.step(x, &self.embedding.triangles, &self.references, self.energy) {
            Some(e) => {
                let decrease = (self.energy - e) / self.energy;
                self.energy = e;
                self.decreases.push(decrease);
                self.finished = decrease < STALLED;
                true
            }
            None => {
                self.finished = true;
                false
            }
        }
    }

    /// The improved embedding and what the improvement did.
    pub(crate) fn finish(self) -> (SphereEmbedding, Improvement) {
        let report = Improvement {
            iterations: self.decreases.len(),
            energy_before: self.energy_before,
            energy_after: self.energy,
        };
        (self.embedding, report)
    }
}

/// What a Newton-like step of one triangulation needs, made once: the
/// proxy's pattern and symbolic factorisation, where each triangle's terms
/// go in it, and the buffers of the assembly, the factor and the solve.
struct NewtonPlan {
    /// Every vertex pair of a triangle, (larger, smaller), sorted.
    pairs: Vec<(usize, usize)>,
    /// Per triangle, the index in `pairs` of its edges opposite corners
    /// 0, 1, 2 (the edges (1,2), (2,0), (0,1)).
    edge_pairs: Vec<[u32; 3]>,
    proxy: ProxyPattern,
    factor: Vec<f64>,
    scratch: MemBuffer,
    rhs: Mat<f64>,
    coefficient: Vec<f64>,
    diagonal: Vec<f64>,
    basis: Vec<[Vec3; 2]>,
    trial: Vec<Vec3>,
    frozen: Vec<bool>,
}

impl NewtonPlan {
    fn new(n: usize, triangles: &[[u32; 3]], slot: Option<&[u32]>) -> Option<NewtonPlan> {
        // The proxy's pattern: every vertex pair of a triangle, 2 × 2 blocks.
        let key = |t: &[u32; 3], i: usize, j: usize| {
            let (a, b) = (t[i] as usize, t[j] as usize);
            (a.max(b), a.min(b))
        };
        let mut pairs: Vec<(usize, usize)> = triangles
            .iter()
            .flat_map(|t| [(1, 2), (2, 0), (0, 1)].map(|(i, j)| key(t, i, j)))
            .collect();
        pairs.sort_unstable();
        pairs.dedup();
        let edge_pairs = triangles
            .iter()
            .map(|t| {
                [(1, 2), (2, 0), (0, 1)].map(|(i, j)| {
                    pairs
                        .binary_search(&key(t, i, j))
                        .expect("a pair of the pattern") as u32
                })
            })
            .collect();
        let own;
        let slot = match slot {
            Some(slot) => slot,
            None => {
                // (larger, smaller), as the pairs are.
                own = vertex_order(n, pairs.iter().map(|&(a, b)| (a as u32, b as u32)));
                &own
            }
        };
        let proxy = ProxyPattern::new(n, &pairs, slot)?;
        let factor = vec![0.0; proxy.cholesky.factor_len()];
        let scratch = MemBuffer::new(proxy.cholesky.scratch());
        Some(NewtonPlan {
            coefficient: vec![0.0; pairs.len()],
            pairs,
            edge_pairs,
            proxy,
            factor,
            scratch,
            rhs: Mat::zeros(2 * n, 1),
            diagonal: vec![0.0; n],
            basis: vec![[[0.0; 3]; 2]; n],
            trial: vec![[0.0; 3]; n],
            frozen: vec![false; n],
        })
    }

    /// One step from the unit points `x` of energy `energy`: the new energy
    /// (and `x` moved) if a halving of it decreased the energy under the
    /// validity predicate, `None` otherwise (`x` unchanged).
    fn step(
        &mut self,
        x: &mut [Vec3],
        triangles: &[[u32; 3]],
        references: &[Reference],
        energy: f64,
    ) -> Option<f64> {
        let n = x.len();
        for (b, &p) in self.basis.iter_mut().zip(x.iter()) {
            *b = tangent_basis(p);
        }
        let basis = &self.basis;
        let (gradient, weights, curvature) = gradient_and_weights(x, triangles, references);
        // Proxy H = Σ_t w_t Hess(D_t), reduced to the tangent planes.
        let coefficient = &mut self.coefficient;
        let diagonal = &mut self.diagonal;
        coefficient.fill(0.0);
        diagonal.fill(0.0);
        for (k, (t, r)) in triangles.iter().zip(references).enumerate() {
            let w = weights[k];
            for (e, &(i, j)) in [(1usize, 2usize), (2, 0), (0, 1)].iter().enumerate() {
                let c = w * r.cot[e];
                let (a, b) = (t[i] as usize, t[j] as usize);
                diagonal[a] += c;
                diagonal[b] += c;
                coefficient[self.edge_pairs[k][e] as usize] -= c;
            }
        }
        let proxy = &mut self.proxy;
        let regular = 1e-9 * diagonal.iter().map(|d| d.abs()).sum::<f64>() / n as f64;
        let values = &mut proxy.values;
        values.fill(0.0);
        for (v, &sum) in diagonal.iter().enumerate() {
            // A little Levenberg–Marquardt damping on each vertex's own stiffness.
            let d = sum * (1.0 + 1e-3) + regular;
            values[proxy.diagonal[v][0] as usize] += d;
            values[proxy.diagonal[v][2] as usize] += d;
        }
        for (k, &(hi, lo)) in self.pairs.iter().enumerate() {
            let c = coefficient[k];
            for a in 0..2 {
                for b in 0..2 {
                    values[proxy.pair[k][2 * a + b] as usize] +=
                        c * dot(basis[hi][a], basis[lo][b]);
                }
            }
        }
        // The rank-one part c (∂a)(∂a)ᵀ of each triangle, in tangent coordinates.
        for (k, (t, (c, area_gradient))) in triangles.iter().zip(&curvature).enumerate() {
            let reduced: [[f64; 2]; 3] = [0, 1, 2].map(|i| {
                let b = &basis[t[i] as usize];
                [dot(b[0], area_gradient[i]), dot(b[1], area_gradient[i])]
            });
            for i in 0..3 {
                for j in 0..3 {
                    let (vi, vj) = (t[i] as usize, t[j] as usize);
                    if vi < vj {
                        continue;
                    }
                    if vi == vj {
                        let d = &proxy.diagonal[vi];
                        values[d[0] as usize] += c * reduced[i][0] * reduced[j][0];
                        values[d[1] as usize] += c * reduced[i][1] * reduced[j][0];
                        values[d[2] as usize] += c * reduced[i][1] * reduced[j][1];
                        continue;
                    }
                    // Corners i ≠ j: the edge opposite the third corner.
                    let pair = self.edge_pairs[k][3 - i - j] as usize;
                    for a in 0..2 {
                        for b in 0..2 {
                            values[proxy.pair[pair][2 * a + b] as usize] +=
                                c * reduced[i][a] * reduced[j][b];
                        }
                    }
                }
            }
        }
        let matrix = SparseColMatRef::new(proxy.pattern.as_ref(), &proxy.values);
        let stack = MemStack::new(&mut self.scratch);
        if !proxy.cholesky.factorize(&mut self.factor, matrix, stack) {
            return None;
        }
        let row = &proxy.row;
        for v in 0..n {
            self.rhs[(row[v], 0)] = -dot(gradient[v], basis[v][0]);
            self.rhs[(row[v] + 1, 0)] = -dot(gradient[v], basis[v][1]);
        }
        let stack = MemStack::new(&mut self.scratch);
        proxy
            .cholesky
            .solve_in_place(&self.factor, self.rhs.as_mut(), stack);
        let step = &self.rhs;
        let largest = (0..n)
            .map(|v| step[(row[v], 0)].hypot(step[(row[v] + 1, 0)]))
            .fold(0.0, f64::max);
        let mut alpha = if largest > LARGEST_TURN {
            LARGEST_TURN / largest
        } else {
            1.0
        };
        let frozen = &mut self.frozen;
        frozen.fill(false);
        let trial = &mut self.trial;
        for _ in 0..HALVINGS {
            // A step that turns triangles over holds their vertices back and
            // is tried again at the same length, so that one tight spot does
            // not shorten the step of the whole mesh.
            let mut found = false;
            for _ in 0..FREEZE_ROUNDS {
                for v in 0..n {
                    trial[v] = if frozen[v] {
                        x[v]
                    } else {
                        let d = add(
                            scale(basis[v][0], step[(row[v], 0)]),
                            scale(basis[v][1], step[(row[v] + 1, 0)]),
                        );
                        normalize(add(x[v], scale(d, alpha)))
                    };
                }
                let mut flipped = false;
                for t in triangles {
                    let [a, b, c] = t.map(|v| trial[v as usize]);
                    if orientation(a, b, c) <= 0.0 {
                        flipped = true;
                        for &v in t {
                            frozen[v as usize] = true;
                        }
                    }
                }
                if !flipped {
                    found = true;
                    break;
                }
            }
            // No triangle turned over (checked exactly above): bijective
            // iff it still covers the sphere once.
            if found {
                let e = total_energy(trial, triangles, references);
                if e < energy && (degree(trial, triangles) - 1.0).abs() < DEGREE_TOLERANCE {
                    x.copy_from_slice(trial);
                    return Some(e);
                }
            }
            alpha *= 0.5;
        }
        None
    }
}

/// The Tutte start crowds the mesh towards the north pole (the centre of
/// T) and leaves the start face's Steiner triangles most of the south. A
/// Möbius dilation about the north pole — stereographic projection from the
/// south pole, scaling by s, back — spreads the north and shrinks the south;
/// it keeps the Steiner vertex at the south pole. The s of least energy among
/// 2^(k/2), k = 0…32, whose result passes the validity predicate, is taken.
fn balanced(
    unit: &[Vec3],
    triangles: &[[u32; 3]],
    references: &[Reference],
    steiner: usize,
) -> Vec<Vec3> {
    let dilated = |s: f64| -> Vec<Vec3> {
        unit.iter()
            .enumerate()
            .map(|(v, p)| {
                if v == steiner || p[2] <= -1.0 {
                    return [0.0, 0.0, -1.0];
                }
                let (x, y) = (s * p[0] / (1.0 + p[2]), s * p[1] / (1.0 + p[2]));
                let r2 = x * x + y * y;
                [
                    2.0 * x / (1.0 + r2),
                    2.0 * y / (1.0 + r2),
                    (1.0 - r2) / (1.0 + r2),
                ]
            })
            .collect()
    };
    // The valid dilation of least energy (s = 1 is the start itself): the
    // energies first, then the predicate from the lowest up, so that it is
    // decided for one or two dilations instead of every record on the way.
    let scale_of = |k: usize| f64::powf(2.0, 0.5 * k as f64);
    let mut energies: Vec<(f64, usize)> = (0..=32)
        .map(|k| {
            let e = if k == 0 {
                total_energy(unit, triangles, references)
            } else {
                total_energy(&dilated(scale_of(k)), triangles, references)
            };
            (e, k)
        })
        .collect();
    energies.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, k) in energies {
        if k == 0 {
            return unit.to_vec();
        }
        let trial = dilated(scale_of(k));
        if validity(&trial, triangles).is_bijective() {
            return trial;
        }
    }
    unit.to_vec()
}

/// The proxy matrix's fixed lower-triangle pattern in 2 × 2 blocks (one per
/// vertex and one per vertex pair of a triangle), its rows already in a
/// fill-reducing order (vertex v's two rows at `row[v]`, `row[v] + 1`), so
/// that no factorisation permutes; where each block's entries sit in the
/// values array, and its symbolic factorisation.
struct ProxyPattern {
    pattern: SymbolicSparseColMat<usize>,
    cholesky: SparseCholesky,
    values: Vec<f64>,
    /// Per vertex: its first row.
    row: Vec<usize>,
    /// Per vertex: (0,0), (1,0), (1,1) of its diagonal block.
    diagonal: Vec<[u32; 3]>,
    /// Per pair (hi, lo): (a, b) at 2a + b.
    pair: Vec<[u32; 4]>,
}

impl ProxyPattern {
    /// For `n` vertices linked by `pairs`, vertex v eliminated `slot[v]`-th.
    fn new(n: usize, pairs: &[(usize, usize)], slot: &[u32]) -> Option<ProxyPattern> {
        let row: Vec<usize> = slot.iter().map(|&k| 2 * k as usize).collect();
        // Entry ((u, a), (v, b)) of the symmetric matrix, in its lower triangle.
        let at = |u: usize, a: usize, v: usize, b: usize| {
            let (r, c) = (row[u] + a, row[v] + b);
            (r.max(c), r.min(c))
        };
        let mut triplets = Vec::with_capacity(3 * n + 4 * pairs.len());
        for v in 0..n {
            for (a, b) in [(0, 0), (1, 0), (1, 1)] {
                let (r, c) = at(v, a, v, b);
                triplets.push(Triplet::new(r, c, 0.0));
            }
        }
        for &(hi, lo) in pairs {
            for a in 0..2 {
                for b in 0..2 {
                    let (r, c) = at(hi, a, lo, b);
                    triplets.push(Triplet::new(r, c, 0.0));
                }
            }
        }
        let matrix =
            SparseColMat::<usize, f64>::try_new_from_triplets(2 * n, 2 * n, &triplets).ok()?;
        let pattern = matrix.symbolic().to_owned().ok()?;
        let position = |(r, c): (usize, usize)| -> u32 {
            let start = pattern.col_ptr()[c];
            let rows = &pattern.row_idx()[start..pattern.col_ptr()[c + 1]];
            (start + rows.binary_search(&r).expect("an entry of the pattern")) as u32
        };
        let diagonal = (0..n)
            .map(|v| [(0, 0), (1, 0), (1, 1)].map(|(a, b)| position(at(v, a, v, b))))
            .collect();
        let pair = pairs
            .iter()
            .map(|&(hi, lo)| {
                [(0, 0), (0, 1), (1, 0), (1, 1)].map(|(a, b)| position(at(hi, a, lo, b)))
            })
            .collect();
        let cholesky = SparseCholesky::presorted(&matrix);
        let values = vec![0.0; pattern.row_idx().len()];
        Some(ProxyPattern {
            pattern,
            cholesky,
            values,
            row,
            diagonal,
            pair,
        })
    }
}

/// A fill-reducing elimination order of the vertex graph `pairs` (each
/// once, larger index first) of `n` vertices, as each vertex's place:
/// nested dissection or minimum degree, whichever factor is smaller (the
/// proxy's 2 × 2 blocks keep the ratio).
pub(crate) fn vertex_order(n: usize, pairs: impl Iterator<Item = (u32, u32)>) -> Vec<u32> {
    let links: Vec<(u32, u32)> = pairs.collect();
    fill_reducing_slots(n, &links)
}
